# Arena scenario `swap` (issue 11, ours): two groups in facing columns 7 m apart exchange sides
# head-on; every robot's goal is the start of the robot facing it, so each pair meets nose to
# nose in the middle. Each world rotates the formation about the map centre and jitters every
# start and goal by up to 0.1 m per axis, so no two episodes are the same.
# Step limit: 1000 steps (100 s) for a 7 m straight line (32 s at 0.22 m/s): 3x the straight
# trip leaves room to queue and go round; ORCA and APF finish far inside it (docs/arena.md).
generator: swap
map_size: [12.0, 12.0]    # [m]
robots: 8                 # default robot count (4 a side)
distance: 7.0             # [m] between the columns
spacing: 1.0              # [m] between neighbours in a column
jitter: 0.1               # [m] per axis, uniform, starts and goals independently
random_rotation: true     # rotate each world's formation at random
max_steps: 1000           # 0.1 s steps
