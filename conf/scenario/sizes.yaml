# the severity levels of dataset schema version 1: ranges of the fault sizes (a crack's depth,
# a spall's length, width and depth), adjacent without overlap (one level's upper end may be
# the next one's lower end; SI units). A crack's depth trades against its angle, so faults of
# two levels can weaken the tooth alike (docs/dataset.md); kept to rebuild datasets of that
# definition (scenario=sizes).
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
severity_definition: sizes
