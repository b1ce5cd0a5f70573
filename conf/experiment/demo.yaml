# @package _global_
# The main job's recipe (`make demo`, the README's first command): the tooth-symmetry
# classifier (model=tooth_cnn) on `broad` records of 3.5 s with the pinion's encoder and a
# healthy reference record per instance (channels=[housing_acceleration,pinion_angle]
# window_samples=65536 windows_per_instance=1 record_duration=3.5 reference.record=true),
# trained against the references (withheld from a quarter of the windows, so that one model
# diagnoses with and without), on a cosine schedule. The encoder's width is halved against
# the model's default (16, per-tooth features 32: 2.5 times cheaper a step) to keep the demo
# under 15 minutes on 2 cores; experiment=full trains the default width on more records.
# The quality targets are measured with it (docs/results.md).
#   python -m train experiment=demo data.path=outputs/demo/broad.h5 "data.extra_eval=[...]"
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
    shift: 0            # the encoder's angle: no circular shift
    snr_db: [10, 40]    # more noise draws on top of the records' own 3-30 dB
trainer:
  max_epochs: 20
  patience: 20
  noise_realisations: 2
