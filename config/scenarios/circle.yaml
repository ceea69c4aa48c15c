# Circle crossing on an open map (Bi et al. 2025, Section 5.2, Table 2: 2, 3, 4, 6, 8 robots).
# Robots start evenly on a circle around the map centre, facing it; each goal is the antipode of
# its start, so every robot crosses the centre. Paper: 15 m x 15 m, no obstacles; the circle
# radius is not given (4.5 m here: 9 m straight line, the paper's GNN-RL-APF trajectories are
# 9.2-13.5 m). Episodes differ (issue 11): each world rotates the formation at random, draws its
# radius in 4.5 +- 0.2 m and moves each robot's angle by up to +-5 % of the even spacing; with
# more robots than a 4.3 m circle holds 1 m apart the radius grows (8-24 robots: 4.5 m, 32:
# 5.87 m, 36: 6.57 m; the map holds up to 38).
generator: circle
map_size: [15.0, 15.0]    # [m] width, height
robots: 4                 # default robot count (override per call)
radius: 4.5               # [m] start circle radius around the map centre
min_spacing: 1.0          # [m] between neighbouring starts
random_rotation: true     # rotate each world's formation by a random angle
radius_jitter: 0.2        # [m] each world's radius: radius + U(-0.2, 0.2)
spacing_jitter: 0.1       # each robot's angle: + U(-0.05, 0.05) x the even spacing 2 pi / N
grow_radius: true         # enlarge the radius as min_spacing needs for many robots
max_steps: 1000           # episode limit (0.1 s steps)
