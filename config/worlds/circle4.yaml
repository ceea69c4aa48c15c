# The paper's circle crossing (Bi et al. 2025, Section 5.2, Table 2) with 4 robots: starts evenly
# on a 4.5 m circle around the centre of an open 15 m x 15 m map, each goal the antipode of its
# start (9 m straight line), every robot crossing the centre. `make demo` runs this world.
#
# A world file is either a simulator scenario (config/scenarios/<scenario>.yaml sampled with
# `seed`, `robots` replacing its robot count, `overrides` replacing its keys), or an explicit
# world (see room2.yaml). `namespace` names the robots (default tb3_{i}: /tb3_0, /tb3_1, ...).
scenario: circle
robots: 4
seed: 0
overrides:            # the paper formation exactly (no per-episode rotation or jitter)
  random_rotation: false
  radius_jitter: 0.0
  spacing_jitter: 0.0
