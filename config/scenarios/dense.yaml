# Dense random obstacles, robots crossing diagonally (Section 5.4, Table 5).
# Not given in the paper: map size, obstacle count and size; chosen 20 m x 20 m, 30 obstacles,
# starts inset 2.5 m from the walls: 21.2 m straight line (the paper's averages: 20.7-20.9 m).
generator: crossing
map_size: [20.0, 20.0]    # [m]
robots: 4
inset: 2.5                # [m]
min_spacing: 1.0          # [m]
jitter: 0.25              # [m] each start and goal moves by U(-0.25, 0.25) per axis: episodes differ
obstacles:
  count: [30, 30]
  circle_fraction: 0.5
  size: [0.2, 1.0]        # [m]
  clearance: 1.0          # [m]
  gap: 0.5                # [m]
  wall_clearance: 0.5     # [m]
max_steps: 2000
