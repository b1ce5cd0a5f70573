# python -m train data.path=FILE [experiment=rig_demo] [model=cnn1d|resnet1d|...] [scheduler=none|cosine] [trainer.max_epochs=...] [seed=...]
defaults:
  - train_schema       # train/config.py: the types and keys of every field
  - data: default
  - model: cnn1d
  - optim: adamw
  - scheduler: none
  - trainer: default
  - experiment: null     # a named recipe over the groups, e.g. experiment=rig_demo (make demo)
  - _self_

seed: 0
baseline: true
# the quality targets of the project, set against the results in report.md (not
# thresholds of any test); null: no such section
# (the reference_* ones with the reference records, data.reference=true; the CNN must stay
# ahead of the feature baseline on every set)
targets:
  fault_type_accuracy: 0.95         # on the test split
  severity_macro_f1: 0.85           # on the test split
  reference_fault_type_accuracy: 0.99
  reference_severity_macro_f1: 0.90
  shifted_set: rig_shifted          # the data.extra_eval set (file stem) of the shifted domain
  shifted_fault_type_accuracy: 0.85
  shifted_reference_fault_type_accuracy: 0.95
  heldout_set: rig_heldout          # the data.extra_eval set (file stem) of the held-out domain
  heldout_fault_type_accuracy: 0.85
  heldout_reference_fault_type_accuracy: 0.95
output_dir: ${hydra:runtime.output_dir}

# without output_dir=, a time-stamped folder of outputs/train/ (Hydra's run folder, which
# follows output_dir= when one is given: train/__main__.py)
hydra:
  run:
    dir: outputs/train/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: outputs/multirun/train/${now:%Y-%m-%d_%H-%M-%S}
  job:
    chdir: false
