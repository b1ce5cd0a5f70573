# python -m train.evaluate checkpoint=PATH data.path=FILE [data.split=auto|test|val|train|all]
# checkpoint=[PATH1,PATH2]: the ensemble of the checkpoints (mean class probabilities)
checkpoint: ???
data:
  path: ???
  split: auto   # the test split of the checkpoint's own training data, all of any other
out_dir: null      # a directory: confusion matrices as figures, predictions CSV, metrics JSON
device: auto       # cuda when present, else cpu; or cpu, cuda, cuda:N
reference: auto    # diagnose against each instance's healthy reference record (/reference):
                   # true, false, or auto (where the checkpoint was trained with them and the
                   # dataset holds them)
eval_turns: null   # tsa_cnn: logits averaged over this many equal turns of the averages
                   # (null: the checkpoint's own model.eval_turns)
defaults:
  - override hydra/job_logging: disabled   # nothing written but what is asked for
  - _self_
hydra:
  run:
    dir: .
  output_subdir: null
  job:
    chdir: false
