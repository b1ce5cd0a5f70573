max_epochs: 30
patience: 6               # early stopping on the monitored validation metric
monitor: [fault_type, severity]  # the checkpoint and the early stopping follow the mean of
                          # these tasks' validation macro-F1s (or one task's: monitor=fault_type)
device: auto              # cuda when present, else cpu (deterministic)
resume: true              # continue from last.pt in the output directory
loss_weights: {fault_type: 1.0, severity: 1.0, location: 0.5, fault_size: 0.0}
                          # fault_size > 0: a regression head for the largest crack depth and
                          # spall length, width and depth (train/data.py SIZE_TARGETS), MSE
cache_front_end: auto     # a model's epoch-invariant front end (tsa_cnn's averages) computed once,
                          # augmentation applied exactly to the cached parts (train/cache.py)
noise_realisations: 4     # unit-noise records per window for the cached noise augmentation
