# Stage 5 (issue 12): DAgger from the privileged expert with a smaller soft clearance to the
# neighbours (robot_soft 0.40 m instead of 0.70 m; every other teacher setting as in stages 3-4),
# starting from the stage-3 policy (stage 4, config/train/gnn-rl-apf-dagger-tb3-crowd.yaml, lost
# circle 32 / 16 on validation: 81.2 / 98.2 % against stage 3's 98.2 / 100 %). Why: the
# paths. Through the default pipeline under `tb3` (seed 555, 4 episodes, the teacher's raw action
# in place of the policy's), robot_soft 0.40 gives the teacher 17.2 % extra distance on circle 16
# (0.70: 23.3 %) at the same 100 % success, doorway 4 19.8 % (28.6 %) at 100 %, corridor 6 the
# same 95.8 % (28.8 / 24.8 %); 0.50 gave 17.6 %, a lower k_rep nothing. Groups as in stage 3
# (up to 20 robots), maps as in stage 4 (the trap only in the group of 4). Training seeds 8xx; the arena evaluates on seed 2026, validation on seed 4242.
# Resumable: `gnn-rl-nav train --config THIS --out runs/gnn-rl-apf-dagger-tb3-short --resume`.
# Every key is a TrainSettings field (gnn_rl_nav/train/ppo.py).
method: gnn-rl-apf
seed: 8
init_policy: checkpoints/gnn-rl-apf-stage3.pt   # stage 3 (shipped; its card beside it)
robots: [4, 8, 12, 20]
worlds: [8, 5, 4, 3]
realism: [ideal, train, 'train:scan_hz=10.0', train]
curriculum_steps: 0
maps: [train_open, train_obstacles, train_swap, circle, doorway, corridor, trap]
map_weights: [0.05, 0.1, 0.1, 0.25, 0.2, 0.2, 0.1]
bc_iterations: 24           # DAgger iterations
expert_geodesic: true       # the privileged teacher (the policy never sees the map)
expert:
  robot_soft: 0.40          # [m] (ExpertSettings default 0.70)
bc_rollout: 64
bc_updates: 80
bc_dataset: 400000
bc_beta_start: 0.3          # the start is the stage-3 student: most steps are its own
bc_beta_final: 0.0
bc_lr: 0.0002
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
