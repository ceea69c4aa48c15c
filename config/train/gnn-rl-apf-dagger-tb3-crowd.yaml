# Stage 4 (issue 12): more DAgger from the same privileged expert as stage 3
# (config/train/gnn-rl-apf-dagger-tb3.yaml), starting from the stage-3 policy, in larger crowds
# (up to 32 robots) and with more weight on the walled maps (doorway, corridor, trap). Why:
# through the default pipeline under `tb3` (seed 555, 4 episodes of circle 32) the teacher reaches
# 99.2 % (extra distance 27 %) where the stage-3 student reaches 96.9 % (34.5 %); the arena (seed
# 2026) has the student at 75.0 % on doorway 4 and 85.7 % on corridor 6, where the privileged
# teacher reaches 100 % on doorway 4 (seed 555). Stage 3 trained on at most 20 robots and
# without the trap map. Critic-only PPO iteration as in stage 3: the actor is the DAgger student.
# Each group draws only the maps that fit its robots (the trap only at 4; at 32 no train_swap,
# doorway, corridor): `training_maker` leaves the others out and says so. Training seeds 7xx; the arena evaluates on seed 2026, validation on seed 4242. Resumable:
# `gnn-rl-nav train --config THIS --out runs/gnn-rl-apf-dagger-tb3-crowd --resume`.
# Every key is a TrainSettings field (gnn_rl_nav/train/ppo.py).
method: gnn-rl-apf
seed: 7
init_policy: checkpoints/gnn-rl-apf-stage3.pt   # stage 3 (shipped until this stage; its card beside it)
robots: [4, 12, 20, 32]
worlds: [6, 4, 3, 2]
realism: [ideal, train, 'train:scan_hz=10.0', train]
curriculum_steps: 0
maps: [train_open, train_obstacles, train_swap, circle, doorway, corridor, trap]
map_weights: [0.05, 0.1, 0.1, 0.25, 0.2, 0.2, 0.1]
bc_iterations: 36           # DAgger iterations
expert_geodesic: true       # the privileged teacher (the policy never sees the map)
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
