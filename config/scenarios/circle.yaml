# Circle crossing on an open map (Bi et al. 2025, Section 5.2, Table 2: 2, 3, 4, 6, 8 robots).
# Robots start evenly on a circle around the map centre, facing it; each goal is the antipode of
# its start, so every robot crosses the centre. Paper: 15 m x 15 m, no obstacles; the circle
# radius is not given (4.5 m here: 9 m straight line, the paper's GNN-RL-APF trajectories are
# 9.2-13.5 m).
generator: circle
map_size: [15.0, 15.0]    # [m] width, height
robots: 4                 # default robot count (override per call)
radius: 4.5               # [m] start circle radius around the map centre
min_spacing: 1.0          # [m] between neighbouring starts (-> at most 28 robots)
random_rotation: false    # true: rotate each world's formation by a random angle
max_steps: 1000           # episode limit (0.1 s steps)
