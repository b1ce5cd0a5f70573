# python -m train.evaluate checkpoint=PATH data.path=FILE [data.split=test|val|train|all]
# checkpoint=[PATH1,PATH2]: the ensemble of the checkpoints (mean class probabilities)
checkpoint: ???
data:
  path: ???
  split: all
out_dir: null
hydra:
  run:
    dir: outputs/evaluate/${now:%Y-%m-%d_%H-%M-%S}
  job:
    chdir: false
