# The broad training domain (the datagen default): everything that differs from one gearbox,
# sensor and rig to another drawn per instance over ranges wide enough that a real rig is one
# sample of them (docs/dataset.md, "Domains"). domain=rig_heldout draws what this one leaves
# out (the classic body model, a crack mouth at the base circle, transfer-path modes below
# 500 Hz and more lightly damped, other accuracy classes) and fixes what this one draws both of
# (the load-dependent Hertz law, the straight crack).
name: broad
# the rig's parts, over wider ranges
housing_frequency_scale: [1.0, 1.0]   # (housing_kind: modes draws the modes themselves)
housing_damping: [0.03, 0.03]
gear_bearing_weight: [0.2, 0.8]       # the far bearing housing's share at the sensor
speed_fluctuation: [0.0, 0.01]        # relative, once per pinion revolution
speed_drift: [0.0, 0.02]              # relative, at speed_drift_order
load_fluctuation: [0.0, 0.1]
runout_pinion: [0.0, 10.0e-6]         # m along the line of action
runout_gear: [0.0, 10.0e-6]
pitch_error: [0.0, 2.0e-6]            # m, three random shaft orders
snr_db: [3.0, 30.0]
adc_bits: 16
adc_headroom: [1.5, 4.0]
exclude: {}
# transfer path: 1-6 modes anywhere in 0.5-9 kHz, damping 1-10 %, gains over 20 dB
housing_kind: modes
housing_modes: [1, 6]
housing_mode_band: [500.0, 9000.0]
housing_low_modes: [0, 0]
housing_mode_damping: [0.01, 0.1]
housing_gain_db: [-20.0, 0.0]
housing_negative_probability: 0.5
# the sensor on either bearing housing, in any direction of the transverse plane (0: the
# tangential direction x, 90: the line of centres y), the anti-alias corner 0.3-0.45 fs
sensor_bearing_probabilities: {pinion: 0.5, gear: 0.5}
sensor_angle_deg: [0.0, 180.0]
anti_alias_cutoff: [0.3, 0.45]
anti_alias_orders: [2, 4, 6, 8]
# noise: white or pink, and a hum at mains (50 or 60 Hz and harmonics) and shaft orders
noise_colour_probabilities: {white: 0.5, pink: 0.5}
pink_low_hz: 20.0
hum_probability: 0.5
hum_to_noise_db: [-10.0, 10.0]
mains_hz: [50.0, 60.0]
hum_harmonics: 5
# operation: the speed's spectrum (orders 2 and 3, a drift at 0.02-0.3 orders, a random
# broadband part), a random load
speed_harmonics: [0.0, 0.003]
speed_drift_order: [0.02, 0.3]
speed_random: [0.0, 0.003]
speed_random_orders: [0.2, 10.0]
speed_random_terms: 8
load_random: [0.0, 0.03]
load_random_orders: [0.2, 10.0]
load_random_terms: 4
# the physics
body_probabilities: {improved: 0.5, halfplane: 0.5}   # Xie 2018 and the half-plane model
crack_mouth_probabilities: {fillet: 1.0, root: 0.0, base: 0.0}   # gearsim.Crack.mouth (a root-chord
                                     # mouth needs a crack steeper than 80°: none)
hertz_probabilities: {constant: 0.5, load_dependent: 0.5}   # gearsim.hertz: the thesis's constant
                                     # law or Palmgren's at the instance's mean load
crack_path_probabilities: {straight: 0.5, curved: 0.5}      # gearsim.Crack.path
mesh_damping_ratio: [0.03, 0.15]
bearing_stiffness_factor: [0.5, 2.0]
bearing_damping_factor: [0.5, 2.0]   # log-uniform, x/÷ 2: the exponential integrator
                                     # propagates the overdamped bearing modes exactly at any
                                     # damping (method=rk4's grid would halve its step at 2x)
manufacturing: iso1328               # per-tooth ISO 1328-1 deviations (gearsim.manufacturing)
accuracy_grades: [5, 6, 7, 8]
