# One robot, one 0.3 m circular obstacle exactly halfway along its 4 m trip (the simulator's
# `single` scenario, 8 m x 8 m). The recorded bag bags/single_obstacle uses it.
scenario: single
seed: 0
