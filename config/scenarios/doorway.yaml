# Arena scenario `doorway` (issue 11, ours): two 5 m x 8 m rooms joined by one door of 0.8-1.2 m
# (uniform) in a 0.2 m wall; each robot starts on a random side and its goal is in the other
# room, so robots cross both ways and must take turns at the door. The door lies at least 1.5 m
# from the outer walls; half of the worlds are turned by 90 degrees.
# Step limit: 1200 steps (120 s). A straight crossing is at most ~9 m (41 s); through the door
# and waiting for the robots coming the other way a competent navigator needs well under 2x
# that: docs/arena.md's solvability line gives every robot's shortest path around the true walls
# (gnn_rl_nav/eval/solvable.py), its longest well inside the limit.
generator: corridor
map_size: [10.0, 8.0]     # [m]
map_size_max: null        # fixed map
robots: 4
wall_thickness: 0.2       # [m] a thin wall: the gap is a door
wall_shift: 0.0           # [m] the wall in the middle
gaps: [1, 1]              # one door
gap_width: [0.8, 1.2]     # [m] door width, uniform
gap_margin: 1.5           # [m] from the door to the outer walls
cross_wall_probability: 0.0
start_spacing: 1.0        # [m]
goal_spacing: 1.0         # [m]
wall_clearance: 0.5       # [m] from starts and goals to any wall
heading: random
max_steps: 1200
