# @package _global_
# The full recipe (up to 2 hours on 2 cores, docs/results.md): the tooth-symmetry classifier
# at its default width on `broad` records of 3.5 s with references, as experiment=demo
# otherwise, 40 epochs. Its datasets (docs/results.md, "Commands"): 3000 `broad` instances
# for training, 300 `rig_shifted` and 300 `rig_heldout` ones of other seeds, all with
# references.
#   python -m train experiment=full data.path=outputs/full/broad.h5 \
#     "data.extra_eval=[outputs/full/rig_shifted.h5,outputs/full/rig_heldout.h5]"
defaults:
  - override /model: tooth_cnn
  - override /scheduler: cosine

data:
  reference: true
  augment:
    shift: 0
    snr_db: [10, 40]
trainer:
  max_epochs: 40
  patience: 40
