# Realism profile `tb3`: what a Turtlebot3 fleet over ROS 2 / DDS sees (the arena's default, and
# `gnn-rl-nav eval`'s). Each number with its source; "assumed" marks a value we chose where no
# measured figure exists for this fleet.
physics_hz: 20.0            # [Hz] ours: 50 ms physics steps, two tick phases a control period and
                            # four scan phases (40 Hz resolves finer at twice the CPU: --realism-set)
control_hz: 10.0            # [Hz] config/navigator.yaml control_rate_hz (the node's tick timer)
async_ticks: true           # every robot runs its own timer (own process, own clock): random phase
scan_hz: 5.0                # [Hz] LDS-01 (ROBOTIS e-Manual, LDS-01 spec): 300 +- 10 rpm = 5 Hz scans
async_scans: true           # each LDS-01 spins freely: random phase per robot
neighbour_delay_s: 0.1      # [s] ~100 ms: a state waits up to one 10 Hz publishing tick, plus the
                            # DDS hop (README: scan-in to cmd_vel-out p50 12.5-14.2 ms on one host,
                            # more over Wi-Fi); the arena issue's "~100 ms"
neighbour_loss: 0.1         # assumed: best-effort /fleet/states over Wi-Fi, 1 message in 10 lost
neighbour_timeout_s: 1.0    # [s] config/navigator.yaml fleet_timeout_s
odom_trans_noise: 0.002     # [m / sqrt(m)] assumed, small: ~6 mm after a 9 m trip (wheel encoders
                            # of a calibrated burger; systematic drift not modelled)
odom_rot_noise: 0.005       # [rad / sqrt(rad)] assumed: ~0.3 deg per turned radian
odom_rot_per_m_noise: 0.002 # [rad / sqrt(m)] assumed: ~0.3 deg after 9 m straight
lidar_noise_std: 0.015      # [m] LDS-01 spec: accuracy +-15 mm at 120-499 mm (+-5 % beyond; not
                            # range-scaled here)
lidar_dropout: 0.01         # assumed: 1 % of beams without return (dark or shiny surfaces)
command_latency_s: 0.05     # [s] assumed: cmd_vel over DDS to turtlebot3_node, then to the OpenCR
                            # board (its motor loop): one physics step
