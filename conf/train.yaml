# python -m train data.path=FILE [model=cnn1d|resnet1d|...] [scheduler=none|cosine] [trainer.max_epochs=...] [seed=...]
defaults:
  - data: default
  - model: cnn1d
  - optim: adamw
  - scheduler: none
  - trainer: default
  - _self_

seed: 0
baseline: true
output_dir: ${hydra:runtime.output_dir}

hydra:
  run:
    dir: outputs/train/${now:%Y-%m-%d_%H-%M-%S}
  job:
    chdir: false
