# healthy, crack, spall, crack+spall; one or two teeth; pinion, gear or both.
# A severity level is a range of the faulty tooth's stiffness loss (the share of the mesh
# stiffness the fault takes away while its tooth meshes, datagen/severity.py), with a gap
# between levels; each fault's size is solved for a loss drawn uniformly in its level's range
# (a crack's depth at its drawn angle and front, a spall's plan form at its drawn aspect,
# depth, place and offset). docs/dataset.md, "Severity", gives the sizes that follow per gear.
fault_type_probabilities: {healthy: 0.25, crack: 0.25, spall: 0.25, crack_spall: 0.25}
location_probabilities: {pinion: 0.5, gear: 0.3, both: 0.2}
two_teeth_probability: 0.3
adjacent_probability: 0.5
same_tooth_probability: 0.5
severity_probabilities: [0.3333333333333333, 0.3333333333333333, 0.3333333333333334]
severity_definition: stiffness_loss
crack_stiffness_loss: [[0.003, 0.0045], [0.009, 0.0135], [0.027, 0.036]]
spall_stiffness_loss: [[0.001, 0.0015], [0.003, 0.0045], [0.009, 0.0135]]
spall_aspect: [0.1, 0.5]            # length along the tooth height / width across the face
spall_depth_range: [0.1e-3, 1.0e-3] # m, any level (a spall deeper than the Hertzian approach
                                    # takes the contact off its area whatever its depth)
# the crack angle and front are drawn at every level as below; the size ranges of the
# "sizes" definition (scenario=sizes) are kept here for reference and for nearest_single_type
crack_depth: [[0.3e-3, 0.8e-3], [0.8e-3, 1.5e-3], [1.5e-3, 2.5e-3]]
crack_angle_deg: [35.0, 55.0]
crack_front_probabilities: {uniform: 0.8, linear: 0.1, parabolic: 0.1}
spall_length: [[0.5e-3, 1.0e-3], [1.0e-3, 2.0e-3], [2.0e-3, 3.0e-3]]
spall_width_fraction: [[0.1, 0.2], [0.2, 0.35], [0.35, 0.5]]
spall_depth: [[0.1e-3, 0.3e-3], [0.3e-3, 0.6e-3], [0.6e-3, 1.0e-3]]
