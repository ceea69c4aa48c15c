# Training map (ours, added to the three of Section 4.6): a crossing where every robot heads for
# the far side of a circle, so encounters of many robots at once are common in training. Smaller
# than the Table 2 map and rotated at random per world, so it is not the evaluation layout.
generator: circle
map_size: [10.0, 10.0]    # [m] width, height
robots: 6                 # default robot count (override per call)
radius: 3.5               # [m] start circle radius around the map centre
min_spacing: 1.0          # [m] between neighbouring starts
random_rotation: true     # rotate each world's formation by a random angle
radius_jitter: 0.0        # [m] no radius jitter (the map as it was trained on)
spacing_jitter: 0.0       # even spacing
grow_radius: false        # refuse more robots than the circle holds
max_steps: 800            # episode limit (0.1 s steps)
