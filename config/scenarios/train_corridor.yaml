# Training map 3 of 3 (Section 4.6, Fig. 5): structured map. A box wall divides the map, with 1-2
# gaps; with probability 0.5 a cross wall makes four rooms instead (one gap in each of the four
# wall pieces). Every robot starts on one side of the dividing wall and has its goal on the
# other, so robots meet in the gaps. Half of the worlds are turned by 90 degrees.
generator: corridor
map_size: [10.0, 10.0]    # [m]
map_size_max: [14.0, 14.0]  # [m]
robots: 4
wall_thickness: 0.2       # [m]
wall_shift: 1.0           # [m] largest offset of a wall from the centre line
gaps: [1, 2]              # gaps in the dividing wall (without a cross wall)
gap_width: [1.0, 1.6]     # [m]
gap_margin: 0.5           # [m] from a gap to a wall end or junction
cross_wall_probability: 0.5
start_spacing: 1.0        # [m]
goal_spacing: 1.0         # [m]
wall_clearance: 0.5       # [m] from starts and goals to any wall
heading: random
max_steps: 800
