# Training map 2 of 3 (Section 4.6, Fig. 5): random obstacles ("the location and number of
# obstacles were changed randomly"), random starts and goals; map side uniform in [10, 14] m.
generator: random
map_size: [10.0, 10.0]    # [m]
map_size_max: [14.0, 14.0]  # [m]
robots: 4
start_spacing: 1.0        # [m]
goal_spacing: 1.0         # [m]
wall_clearance: 0.5       # [m]
min_start_goal: 4.0       # [m]
heading: random
obstacles:
  count: [0, 25]          # uniform per world
  circle_fraction: 0.5
  size: [0.2, 1.2]        # [m]
  clearance: 0.5          # [m] from starts and goals
  gap: 0.4                # [m]
  wall_clearance: 0.3     # [m]
max_steps: 800
