# time-synchronous averages of pinion and gear from a pinion_angle encoder, each with its residual
# after the tooth-mesh average, and a WDCNN branch for each (train/models/synchronous.py).
# Needs long windows with the encoder: channels=[housing_acceleration,pinion_angle],
# window_samples=16384 record_duration=1.0 (11 pinion revolutions at 800 rpm) or longer, and
# data.augment.shift=0. See docs/training.md.
_target_: train.models.synchronous.SynchronousAverages
_recursive_: false
averaging:                  # order tracking and the averages (train/models/averaging.py)
  angle_channel: -1
  pinion_teeth: auto        # from the dataset's gear pair
  gear_teeth: auto
  samples_per_mesh: 40      # grid points per tooth mesh (1040 a pinion revolution of seed_dynamics)
  pinion_revolutions: auto  # every whole revolution the slowest window holds (10 and 8 at 16384
  gear_revolutions: auto    # samples and 800 rpm, 21 and 17 at 32768); or a number
  max_pinion_revolutions: auto  # each window averages every whole revolution it holds, up to
  max_gear_revolutions: auto    # what the fastest window holds (less noise in faster windows;
                                # 65 and 54 on the demo's records); null: exactly the counts
                                # above in every window (docs/training.md)
  lanczos_taps: 8           # band-limited order tracking (train.frontend.order_track)
  cutoff: 0.8               # low-pass at 0.8 of the lower Nyquist rate (no aliasing)
residuals:                  # each branch's channels besides its average and residual
  whitened: true            # the residual cepstrally pre-whitened (train.frontend.whiten)
  clipped: true             # the residual with its strong lines clipped (clip_lines)
  line_clip: 3.0            # the clipping level, times the median order magnitude
  noise_scaled: true        # the clipped residual in units of its noise floor (noise_floor)
random_turn: true           # training: each average turned by a random angle (augmentation)
factorised_fault_type: false  # true: the fault-type head is two detectors, crack and spall present
eval_turns: 8               # evaluation: logits averaged over 8 equal turns of the averages (the
                            # per-epoch validation uses one)
inner:                      # its features are used, one copy per branch
  _target_: train.models.wdcnn.WDCNN
  first_kernel: 32
  first_stride: 2           # 20 points per tooth mesh after it (4: 10)
  width: 32
  blocks: 4
  dropout: 0.2
  standardise: false        # keeps the levels relative to the window's RMS
  global_pool: avgmax
  padding: zeros            # or circular (the averages are periodic)
