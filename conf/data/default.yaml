path: ???                 # a dataset written by python -m datagen
batch_size: 64
num_workers: 0
augment:
  noise: 0.05             # std of added white noise (normalised units)
  snr_db: null            # [low, high] dB: noise at an SNR drawn per window (relative to its RMS)
  gain: 0.1               # max relative gain change
  shift: 256              # max circular shift (samples)
train_windows: null       # a number: train on a seeded random subset of that many training windows
                          # (nested for one seed; learning curves)
extra_eval: []            # further datasets evaluated whole, e.g. a rig_shifted file
