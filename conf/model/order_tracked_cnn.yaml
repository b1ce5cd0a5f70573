# the WDCNN behind order tracking from a pinion_angle encoder channel (train/models.py); needs a
# dataset generated with channels=[housing_acceleration,pinion_angle] and data.augment.shift=0
_target_: train.models.OrderTracked
_recursive_: false
angle_channel: -1
samples_per_rev: 1024
revolutions: 2
average: false
inner:
  _target_: train.models.WDCNN
  first_kernel: 64
  first_stride: 16
  width: 32
  blocks: 4
  dropout: 0.2
  standardise: true
