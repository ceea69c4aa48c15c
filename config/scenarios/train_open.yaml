# Training map 1 of 3 (Section 4.6, Fig. 5): open map, random starts and goals. Small maps so
# that robots meet; each world's side is uniform in [8, 12] m. The robot count is the caller's.
generator: random
map_size: [8.0, 8.0]      # [m] smallest map
map_size_max: [12.0, 12.0]  # [m] largest map
robots: 4
start_spacing: 1.0        # [m]
goal_spacing: 1.0         # [m]
wall_clearance: 0.5       # [m]
min_start_goal: 3.0       # [m]
heading: random
obstacles:
  count: [0, 0]
  circle_fraction: 0.5
  size: [0.2, 1.0]
  clearance: 0.5
  gap: 0.5
  wall_clearance: 0.3
max_steps: 600
