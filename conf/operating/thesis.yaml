# the thesis's operating point alone: 1000 rpm at the pinion and about 30 N·m of load, as in
# its dynamic simulation (the seed text's Table 6 paragraph); its rig ran at 1000 rpm too
speed_rpm: [1000.0, 1000.0]
load_torque: [30.0, 30.0]
