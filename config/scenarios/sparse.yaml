# Sparse random obstacles, robots crossing diagonally (Section 5.4, Table 4, Fig. 8).
# Paper: "randomly generated obstacle maps", 4 robots moving corner to opposite corner. Not given:
# map size, obstacle count and size; chosen 15 m x 15 m, 10 obstacles (circles and boxes,
# 0.2-1.0 m across), starts inset 2 m from the walls: 15.6 m straight line (the paper's average
# trajectories are 13.7-15.3 m). With more than 4 robots the extra starts continue evenly along
# the inset square (8 robots: corners and side midpoints); goals are the starts reflected through
# the map centre.
generator: crossing
map_size: [15.0, 15.0]    # [m]
robots: 4                 # default robot count
inset: 2.0                # [m] from the walls to the square of starts and goals
min_spacing: 1.0          # [m] smallest distance between two starts
jitter: 0.25              # [m] each start and goal moves by U(-0.25, 0.25) per axis: episodes differ
obstacles:
  count: [10, 10]         # obstacles per world (inclusive range)
  circle_fraction: 0.5    # probability that an obstacle is a circle (else an axis-aligned box)
  size: [0.2, 1.0]        # [m] circle diameter / each box side, uniform
  clearance: 1.0          # [m] from every start and goal to an obstacle surface
  gap: 0.5                # [m] between obstacles (bounding circles): robots can pass between
  wall_clearance: 0.5     # [m] between an obstacle and the walls
max_steps: 1500
