# Realism profile `train`: the `tb3` profile (config/realism/tb3.yaml, every source there) as the
# PPO trainer can use it. PPO takes one transition per robot and decision, so every robot decides
# in lock-step at 10 Hz and one physics step is one decision (no per-robot crediting of the
# physics steps between asynchronous ticks yet). What a robot sees is the tb3 world's: 5 Hz scans
# at each robot's own phase (the 3-frame stack 0.2 s apart), late and lossy neighbour states,
# odometry drift, LiDAR noise and dropout. Groups of a training run may override knobs
# (TrainSettings.realism, e.g. `train:scan_hz=10.0`) to randomize the scan rate per group.
physics_hz: 10.0            # [Hz] one physics step per decision (tb3: 20 Hz, two tick phases)
control_hz: 10.0            # [Hz] as tb3
async_ticks: false          # lock-step decisions (tb3: own phase per robot)
scan_hz: 5.0                # [Hz] LDS-01, as tb3
async_scans: true           # own scan phase per robot, as tb3
neighbour_delay_s: 0.1      # [s] as tb3
neighbour_loss: 0.1         # as tb3
neighbour_timeout_s: 1.0    # [s] as tb3
odom_trans_noise: 0.002     # [m / sqrt(m)] as tb3
odom_rot_noise: 0.005       # [rad / sqrt(rad)] as tb3
odom_rot_per_m_noise: 0.002 # [rad / sqrt(m)] as tb3
lidar_noise_std: 0.015      # [m] as tb3
lidar_dropout: 0.01         # as tb3
command_latency_s: 0.1      # [s] tb3's 0.05 s rounded up to the one 0.1 s physics step
