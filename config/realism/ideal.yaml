# Realism profile `ideal`: the synchronous world of the paper (Bi et al. 2025, Section 4.6) and
# of this simulator before realism existed. Every robot scans, decides and moves in lock-step at
# 10 Hz and sees every neighbour's true state at once; perfect odometry and LiDAR. With these
# values gnn_rl_nav.sim.fleet.FleetEnv runs the old code path exactly (bit for bit).
physics_hz: 10.0            # [Hz] one physics step per control period
control_hz: 10.0            # [Hz] the paper's 0.1 s decision period
async_ticks: false          # all robots tick together
scan_hz: 10.0               # [Hz] a new scan at every tick
async_scans: false
neighbour_delay_s: 0.0      # [s] neighbours' states are current
neighbour_loss: 0.0         # nothing is lost
neighbour_timeout_s: 1.0    # [s] (no state ever gets old here)
odom_trans_noise: 0.0       # [m / sqrt(m)] perfect odometry
odom_rot_noise: 0.0         # [rad / sqrt(rad)]
odom_rot_per_m_noise: 0.0   # [rad / sqrt(m)]
lidar_noise_std: 0.0        # [m] noiseless ranges
lidar_dropout: 0.0          # no dropped beams
command_latency_s: 0.0      # [s] commands act at once
