# Arena scenario `corridor` (issue 11, ours): a 14 m x 8 m map whose middle 6 m is solid but for
# one corridor 1.2-1.6 m wide (uniform, at least 1.5 m from the outer walls); robots start in
# either end room (random side each) and have their goal in the other, so they enter the
# corridor from both ends and must pass each other inside it (two burgers need 0.42 m side by
# side). Half of the worlds are turned by 90 degrees.
# Step limit: 1500 steps (150 s). The longest straight trip is ~13 m (59 s); with the
# oncoming robots a competent navigator needs well under 2.5x that (docs/arena.md's
# solvability line: every robot's shortest path around the true walls, gnn_rl_nav/eval/solvable.py).
generator: corridor
map_size: [14.0, 8.0]     # [m]
map_size_max: null
robots: 6
wall_thickness: 6.0       # [m] the corridor's length: the dividing "wall" is the solid middle
wall_shift: 0.0           # [m]
gaps: [1, 1]              # one corridor
gap_width: [1.2, 1.6]     # [m] corridor width, uniform
gap_margin: 1.5           # [m] from the corridor to the outer walls
cross_wall_probability: 0.0
start_spacing: 1.0        # [m]
goal_spacing: 1.0         # [m]
wall_clearance: 0.5       # [m]
heading: random
max_steps: 1500
