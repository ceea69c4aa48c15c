# One robot, one circular obstacle halfway along a 4 m trip (node tests and bags).
generator: single
map_size: [8.0, 8.0]      # [m]
robots: 1                 # exactly 1
start: [2.0, 4.0, 0.0]    # x [m], y [m], yaw [rad]: facing the goal
goal: [6.0, 4.0]          # [m]
obstacle_radius: 0.3      # [m]
obstacle_jitter: 0.0      # [m] uniform offset across the start-goal line (0: exactly between)
max_steps: 400
