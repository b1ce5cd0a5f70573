# Evaluation only: a leave-one-out domain whose parts come from variants and ranges that
# domain=broad leaves out, so that the project measures transfer itself (docs/dataset.md,
# "Domains"): the classic (Sainsot) body model, cracks with their mouth at the base circle,
# transfer paths with a mode below 500 Hz and modes more lightly damped than broad's 1 %; of what
# broad draws both of, one: the load-dependent Hertz law, the straight crack.
name: rig_heldout
housing_frequency_scale: [1.0, 1.0]
housing_damping: [0.03, 0.03]
gear_bearing_weight: [0.2, 0.8]
speed_fluctuation: [0.0, 0.01]
speed_drift: [0.0, 0.02]
load_fluctuation: [0.0, 0.1]
runout_pinion: [0.0, 10.0e-6]
runout_gear: [0.0, 10.0e-6]
pitch_error: [0.0, 2.0e-6]
snr_db: [3.0, 30.0]
adc_bits: 16
adc_headroom: [1.5, 4.0]
exclude: {}
housing_kind: modes
housing_modes: [2, 4]                 # in broad's band ...
housing_mode_band: [500.0, 9000.0]
housing_low_modes: [1, 1]             # ... and one below it
housing_low_band: [250.0, 500.0]
housing_mode_damping: [0.004, 0.01]   # below broad's 1-10 %
housing_gain_db: [-20.0, 0.0]
housing_negative_probability: 0.5
sensor_bearing_probabilities: {pinion: 0.5, gear: 0.5}
sensor_angle_deg: [0.0, 180.0]
anti_alias_cutoff: [0.3, 0.45]
anti_alias_orders: [2, 4, 6, 8]
noise_colour_probabilities: {white: 0.5, pink: 0.5}
pink_low_hz: 20.0
hum_probability: 0.5
hum_to_noise_db: [-10.0, 10.0]
mains_hz: [50.0, 60.0]
hum_harmonics: 5
speed_harmonics: [0.0, 0.003]
speed_drift_order: [0.02, 0.3]
speed_random: [0.0, 0.003]
speed_random_orders: [0.2, 10.0]
speed_random_terms: 8
load_random: [0.0, 0.03]
load_random_orders: [0.2, 10.0]
load_random_terms: 4
body_probabilities: {classic: 1.0}
crack_mouth_probabilities: {fillet: 0.0, root: 0.0, base: 1.0}
hertz_probabilities: {constant: 0.0, load_dependent: 1.0}   # broad draws both laws: the held-out
                                     # rig has one, the load-dependent contact a real one has
crack_path_probabilities: {straight: 1.0, curved: 0.0}      # the thesis's straight crack alone
mesh_damping_ratio: [0.03, 0.15]
bearing_stiffness_factor: [0.5, 2.0]
bearing_damping_factor: [0.5, 1.0]   # the preset's (the thesis's 1.5e5 N s/m) makes the bearing
                                     # modes overdamped (damping ratio about 4): more damping
                                     # only stiffens the integration (its step halves at 2x)
manufacturing: iso1328               # per-tooth ISO 1328-1 deviations, classes unseen in broad
accuracy_grades: [4, 9]
