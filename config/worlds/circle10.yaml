# Ten robots on the paper's 4.5 m circle (15 m x 15 m): the fleet benchmark's world
# (python -m gnn_rl_nav.apps.bench_fleet).
scenario: circle
robots: 10
seed: 0
overrides:            # the paper formation exactly (no per-episode rotation or jitter)
  random_rotation: false
  radius_jitter: 0.0
  spacing_jitter: 0.0
