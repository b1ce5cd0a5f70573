# @package _global_
# The full recipe (`make full`, about 1.5 hours on 2 cores from the demo's rates;
# docs/results.md): the tooth-symmetry classifier on 2000 `broad` records of 3.5 s with
# references, 300 `rig_shifted` and 300 `rig_heldout` ones of other seeds, 30 epochs, at the
# demo's width (16: the default width 32 costs 2.5 times a step, about 2.7 hours for these
# records on one core).
#   python -m train experiment=full data.path=outputs/full/broad.h5 \
#     "data.extra_eval=[outputs/full/rig_shifted.h5,outputs/full/rig_heldout.h5]"
defaults:
  - override /model: tooth_cnn
  - override /scheduler: cosine

model:
  width: 16
  embedding: 32
  hidden: 64
data:
  reference: true
  augment:
    shift: 0
    snr_db: [10, 40]
trainer:
  max_epochs: 30
  patience: 30
  noise_realisations: 2
