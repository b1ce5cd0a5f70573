# the rig's measurement chain at one point of its ranges, for diagnostics (docs/training.md,
# "Without the rig's nuisances"): the housing at the middle of rig's ranges, no speed or load
# fluctuation and no manufacturing errors (as clean), white noise at 20 dB (the middle of
# rig's SNR range) and the 16-bit ADC at a headroom of 2 (as clean's)
name: rig_nominal
housing_frequency_scale: [1.0, 1.0]
housing_damping: [0.035, 0.035]
gear_bearing_weight: [0.5, 0.5]
speed_fluctuation: [0.0, 0.0]
speed_drift: [0.0, 0.0]
load_fluctuation: [0.0, 0.0]
runout_pinion: [0.0, 0.0]
runout_gear: [0.0, 0.0]
pitch_error: [0.0, 0.0]
snr_db: [20.0, 20.0]
adc_bits: 16
adc_headroom: [2.0, 2.0]
exclude: {}
