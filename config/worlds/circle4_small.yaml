# A 4-robot circle crossing on a small map: starts on a 2 m circle in an 8 m x 8 m room (walls
# within lidar range), goals antipodal (4 m straight line). The recorded bag bags/circle4_small
# and the fleet tests use it: a crossing in about 25 s.
scenario: circle
robots: 4
seed: 0
overrides:
  map_size: [8.0, 8.0]
  radius: 2.0
  random_rotation: false
  radius_jitter: 0.0
  spacing_jitter: 0.0
