# Random starts and goals on an open map (Section 5.3, Table 3: 10, 20, 30 robots).
# Paper: 20 m x 20 m, "initial positions and target positions randomly generated". The spacing,
# wall clearance and the start-goal distance are not given; the paper's average trajectories of
# 16.4-18.5 m suggest long trips, hence min_start_goal 10 m (mean straight line ~13.5 m; 8 m
# would give ~12.5 m).
generator: random
map_size: [20.0, 20.0]    # [m] width, height
map_size_max: null        # [m] fixed map size
robots: 10                # default robot count
start_spacing: 1.0        # [m] between any two starts
goal_spacing: 1.0         # [m] between any two goals
wall_clearance: 0.5       # [m] from starts and goals to the walls
min_start_goal: 10.0      # [m] straight-line distance from each start to its goal, at least
heading: random           # random | goal
obstacles:
  count: [0, 0]           # no obstacles
  circle_fraction: 0.5
  size: [0.2, 1.0]
  clearance: 1.0
  gap: 0.5
  wall_clearance: 0.5
max_steps: 2000
