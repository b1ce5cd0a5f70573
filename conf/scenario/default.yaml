# healthy, crack, spall, crack+spall; one or two teeth; pinion, gear or both.
# Severity levels 1-3 have adjacent, non-overlapping size ranges (one level's upper end may be
# the next one's lower end; SI units); see docs/dataset.md.
fault_type_probabilities: {healthy: 0.25, crack: 0.25, spall: 0.25, crack_spall: 0.25}
location_probabilities: {pinion: 0.5, gear: 0.3, both: 0.2}
two_teeth_probability: 0.3
adjacent_probability: 0.5
same_tooth_probability: 0.5
severity_probabilities: [0.3333333333333333, 0.3333333333333333, 0.3333333333333334]
crack_depth: [[0.3e-3, 0.8e-3], [0.8e-3, 1.5e-3], [1.5e-3, 2.5e-3]]
crack_angle_deg: [35.0, 55.0]
crack_front_probabilities: {uniform: 0.8, linear: 0.1, parabolic: 0.1}
spall_length: [[0.5e-3, 1.0e-3], [1.0e-3, 2.0e-3], [2.0e-3, 3.0e-3]]
spall_width_fraction: [[0.1, 0.2], [0.2, 0.35], [0.35, 0.5]]
spall_depth: [[0.1e-3, 0.3e-3], [0.3e-3, 0.6e-3], [0.6e-3, 1.0e-3]]
