# Arena scenario `trap` (issue 11, ours): a local minimum. A wall (or, with probability 0.5, a
# U-shaped cul-de-sac 1 m deep opening toward the robots) 1-3 m wide (uniform) stands in the
# middle of a 10 m x 8 m map; one to four robots start in the band the obstacle covers, 1-3 m
# from the left wall, facing their goals in the same band behind it (7-9 m). A navigator that
# follows the goal's pull alone stops in front of the wall or inside the U.
# Step limit: 1200 steps (120 s). The straight trip is 4-8 m (18-36 s at 0.22 m/s); going round
# a 3 m U costs at most ~5 m more: 2x the longest detoured trip fits (docs/arena.md's
# solvability line: every robot's shortest path around the true walls, gnn_rl_nav/eval/solvable.py).
generator: trap
map_size: [10.0, 8.0]     # [m]
robots: 1                 # default robot count (the arena runs 1 and 4)
wall_length: [1.0, 3.0]   # [m] the wall's (or U's) width across the way, uniform
u_probability: 0.5        # share of U-shaped traps (else a straight wall)
u_depth: 1.0              # [m] length of the U's arms toward the starts
wall_thickness: 0.15      # [m]
centre_shift: 0.5         # [m] the obstacle's centre moves up to this far from the centre line
start_x: [1.0, 3.0]       # [m] starts' x range
goal_x: [7.0, 9.0]        # [m] goals' x range
spacing: 0.6              # [m] between two starts and between two goals
max_steps: 1200
