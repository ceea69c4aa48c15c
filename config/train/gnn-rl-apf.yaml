# Shipped policy gnn-rl-apf: APF in the loop, the policy outputs k_rep (Section 4.3, 4.6).
# Stage 1 of 2 (stage 2: config/train/gnn-rl-apf-stage2.yaml continues from this warm start).
# Every key is a TrainSettings field (gnn_rl_nav/train/ppo.py documents each one).
method: gnn-rl-apf
seed: 1
robots: [2, 4, 6, 8]        # curriculum over robot counts: one group of worlds each
worlds: [24, 16, 10, 8]
curriculum_steps: 60000     # robot-steps with only the <= 4-robot groups
maps: [train_open, train_obstacles, train_corridor]  # the three map types of Section 4.6
map_weights: [0.3, 0.4, 0.3]
bc_iterations: 30           # DAgger warm start from the scripted expert (train/expert.py)
bc_rollout: 64
bc_updates: 60
bc_beta_final: 0.1
bc_lr: 0.001
total_steps: 3000000        # PPO robot-steps after the warm start
rollout: 64
lr: 0.0001
gamma: 0.99
gae_lambda: 0.95
epochs: 3
minibatch: 2048
reward_scale: 0.1
log_std_start: -1.2
critic_warmup: 3
checkpoint_every: 5
threads: 1                  # the machine has 2 cores shared with the rest of the work
reward:
  collision: -30.0          # r_c (Eq. 6)
  path_collision: -30.0     # r_c for a path within R_s of a scan point (Eq. 6)
  goal_weight: 1.0          # r_g (Eq. 7)
  smooth_weight: 0.0005     # w_s (Eq. 8)
  arrival_bonus: 10.0       # added term, not in the paper
  step_penalty: 0.0         # added term, not in the paper (off)
