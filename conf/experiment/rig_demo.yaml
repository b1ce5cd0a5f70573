# @package _global_
# The synchronous-average recipe (model=tsa_cnn, the row to beat in docs/results.md): the synchronous-average
# classifier on `rig` records of 3.5 s with the pinion's encoder
# (channels=[housing_acceleration,pinion_angle] window_samples=65536 windows_per_instance=1
# record_duration=3.5), noise at an SNR drawn from 0-30 dB per window for the noisier
# rig_shifted domain, 45 epochs on a cosine schedule. Its numbers: docs/results.md.
#   python -m train experiment=rig_demo data.path=outputs/demo/rig.h5 "data.extra_eval=[...]"
defaults:
  - override /model: tsa_cnn
  - override /scheduler: cosine

data:
  augment:
    shift: 0            # the encoder's angle: no circular shift
    snr_db: [0, 30]
trainer:
  max_epochs: 45
  patience: 45
