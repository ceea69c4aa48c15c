# An explicit world: two robots swap ends of a 6 m x 4 m room around a box in its middle.
# The map spans [0, W] x [0, H] [m] with walls on its border; obstacles are circles [x, y, r]
# and axis-aligned boxes [xmin, ymin, xmax, ymax] [m]; each robot has a start [x, y, yaw]
# ([m, m, rad], the origin of its odom frame) and a goal [x, y] [m] in the world frame (map).
namespace: tb3_{i}
map_size: [6.0, 4.0]
obstacles:
  circles: [[4.4, 2.9, 0.2]]
  boxes: [[2.6, 1.5, 3.4, 2.5]]
robots:
  - {start: [1.0, 2.0, 0.0], goal: [5.0, 2.0]}
  - {start: [5.0, 2.0, 3.14159], goal: [1.0, 2.0]}
