# Stage 3b (issue 12): DAgger from the privileged expert (gnn_rl_nav/train/expert.py with
# expert_geodesic: shortest paths around the true walls where the goal is out of sight),
# starting from the shipped gnn-rl-apf policy, under the Turtlebot3 realism
# (config/realism/train.yaml) and in crowds of up to 20. Why: through the default pipeline under
# `tb3` (seed 555, 7 episodes, the teacher's raw action in place of the policy's), the plain
# expert reaches 100 % on circle 8 and 16 where the shipped policy reaches 92.9 / 75.9 % (its PPO
# stage drifted away from the expert's right-hand rule in crowds), and the privileged one 100 %
# on doorway 4 and 92.9 % on trap 4 (plain expert 46.4 / 67.9 %, shipped policy 42.9 % doorway). No PPO update of the
# actor: one PPO iteration that trains the critic only (critic_warmup), so the card says DAgger.
# Training seeds 6xx; the arena evaluates on seed 2026. Resumable:
# `gnn-rl-nav train --config THIS --out runs/gnn-rl-apf-dagger-tb3 --resume`.
# Every key is a TrainSettings field (gnn_rl_nav/train/ppo.py).
method: gnn-rl-apf
seed: 6
init_policy: checkpoints/gnn-rl-apf-stage2.pt   # stage 2 (shipped until 2026-12-15; its card beside it)
robots: [4, 8, 12, 20]
worlds: [8, 5, 4, 3]
realism: [ideal, train, 'train:scan_hz=10.0', train]
curriculum_steps: 0
maps: [train_open, train_obstacles, train_corridor, train_swap, circle, doorway, corridor]
map_weights: [0.1, 0.15, 0.1, 0.15, 0.25, 0.1, 0.15]
bc_iterations: 40           # DAgger iterations
expert_geodesic: true       # the privileged teacher (the policy never sees the map)
bc_rollout: 64
bc_updates: 80
bc_dataset: 400000
bc_beta_start: 0.5          # the start is a trained policy: half of the steps are its own
bc_beta_final: 0.0          # the last iterations visit only the student's states
bc_lr: 0.0003
total_steps: 1              # one PPO iteration ...
critic_warmup: 1            # ... that trains the critic only: the actor is the DAgger student
rollout: 64
lr: 0.00002
epochs: 2
minibatch: 2048
reward_scale: 0.1
log_std_start: -2.0
checkpoint_every: 2
threads: 1
reward:
  collision: -30.0          # r_c (Eq. 6)
  path_collision: -30.0     # r_c for a path within R_s of a scan point (Eq. 6)
  goal_weight: 1.0          # r_g (Eq. 7)
  smooth_weight: 0.0005     # w_s (Eq. 8)
  arrival_bonus: 10.0       # added term, not in the paper
  step_penalty: 0.0         # added term, not in the paper (off)
