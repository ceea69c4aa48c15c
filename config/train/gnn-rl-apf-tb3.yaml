# Stage 3 (issue 12, in progress): fine-tune the shipped gnn-rl-apf policy under the Turtlebot3
# realism it meets on the robot (config/realism/train.yaml: 5 Hz LDS-01 scans at each robot's own
# phase, 0.1 s late and 10 % lost neighbour states, odometry drift, LiDAR noise; one group at
# 10 Hz scans), in crowds of up to 16 and on the arena's door and corridor maps (training seeds
# 3xx; the arena evaluates on seed 2026). Resumable: `gnn-rl-nav train --config THIS --out
# runs/gnn-rl-apf-tb3 --resume`. Every key is a TrainSettings field (gnn_rl_nav/train/ppo.py).
method: gnn-rl-apf
seed: 3
init_policy: checkpoints/gnn-rl-apf-stage2.pt   # stage 2 (shipped until 2026-12-15; its card beside it)
robots: [4, 8, 12, 16]
worlds: [8, 5, 4, 3]
realism: [train, train, 'train:scan_hz=10.0', train]
curriculum_steps: 0
maps: [train_open, train_obstacles, train_corridor, train_swap, circle, doorway, corridor]
map_weights: [0.1, 0.15, 0.1, 0.15, 0.2, 0.15, 0.15]
bc_iterations: 0            # no warm start: the shipped policy is the start
total_steps: 3000000        # PPO robot-steps (several sessions: resume)
rollout: 64
lr: 0.00002                 # stage 2's: conservative on a trained policy
gamma: 0.99
gae_lambda: 0.95
epochs: 2
minibatch: 2048
target_kl: 0.02
reward_scale: 0.1
log_std_start: -2.0
critic_warmup: 5            # the critic meets crowds and 5 Hz frames first
checkpoint_every: 2
threads: 1
reward:
  collision: -30.0          # r_c (Eq. 6)
  path_collision: -30.0     # r_c for a path within R_s of a scan point (Eq. 6)
  goal_weight: 1.0          # r_g (Eq. 7)
  smooth_weight: 0.0005     # w_s (Eq. 8)
  arrival_bonus: 10.0       # added term, not in the paper
  step_penalty: 0.0         # added term, not in the paper (off)
