# Stage 2 of 2 for the shipped policy gnn-rl-apf: continue the DAgger warm start of stage 1
# (config/train/gnn-rl-apf.yaml, run folder runs/gnn-rl-apf) with our crossing map added, then PPO.
# Every key is a TrainSettings field (gnn_rl_nav/train/ppo.py documents each one).
method: gnn-rl-apf
seed: 2
init_policy: checkpoints/gnn-rl-apf-stage1.pt   # = runs/gnn-rl-apf/policy_bc.pt, the stage-1 warm start (DAgger phase only)
robots: [2, 4, 6, 8]
worlds: [20, 14, 10, 8]
curriculum_steps: 0
maps: [train_open, train_obstacles, train_corridor, train_swap]
map_weights: [0.2, 0.3, 0.2, 0.3]
bc_iterations: 20
bc_rollout: 64
bc_updates: 60
bc_beta_start: 0.4
bc_beta_final: 0.05
bc_lr: 0.0005
total_steps: 1000000        # PPO robot-steps after the warm start
rollout: 64
lr: 0.00002                 # conservative: stage-1 PPO at 1e-4 with log std -1.2 degraded the policy
gamma: 0.99
gae_lambda: 0.95
epochs: 2
minibatch: 2048
target_kl: 0.02
reward_scale: 0.1
log_std_start: -2.0
critic_warmup: 5
checkpoint_every: 5
threads: 1
reward:
  collision: -30.0          # r_c (Eq. 6)
  path_collision: -30.0     # r_c for a path within R_s of a scan point (Eq. 6)
  goal_weight: 1.0          # r_g (Eq. 7)
  smooth_weight: 0.0005     # w_s (Eq. 8)
  arrival_bonus: 10.0       # added term, not in the paper
  step_penalty: 0.0         # added term, not in the paper (off)
