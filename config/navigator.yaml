# Parameters of the gnn_rl_nav navigator node (gnn_rl_nav/ros/navigator_node.py).
# Keyed /** so one file serves every robot namespace (/tb3_0/navigator, /tb3_1/navigator, ...).
# Per-robot values (initial_pose, robot_name) go on the command line or in the launch file.
# Floating-point parameters must be written with a decimal point (10.0, not 10): ROS 2
# parameters are typed and an integer is refused for a double.
/**:
  ros__parameters:
    method: gnn-rl-apf-lagrangian     # gnn-rl | gnn-rl-apf | gnn-rl-apf-lagrangian
    policy: ''                        # policy file; '' = the shipped one for the method
    k_rep_mode: policy                # policy | scale (k_rep x the policy's) | fixed (k_rep)
    k_rep: 1.0                        # [-] factor (scale) or [m^3] coefficient (fixed)
    r_safe: 0.5                       # [m] APF safety radius R_safe (Eq. 9)
    d_safe: 0.2                       # [m] clearance of every refined segment (Eq. 12)
    refine_solver: ipopt              # ipopt | dual
    max_lin_vel: 0.22                 # [m/s] burger 0.22, waffle pi 0.26
    max_ang_vel: 2.84                 # [rad/s] burger 2.84, waffle pi 1.82
    robot_radius: 0.105               # [m] R_s, neighbours are discs of this radius
    goal_tolerance: 0.2               # [m] arrival radius
    control_rate_hz: 10.0             # [Hz] control tick
    tick_on_scan: true                # also tick as soon as a scan arrives
    sensor_timeout_s: 0.5             # [s] older scan or odometry stops the robot
    comm_radius: 3.5                  # [m] neighbours farther away are left out
    max_neighbours: 6                 # K nearest neighbours the policy sees
    fleet_timeout_s: 1.0              # [s] older fleet states are dropped
    initial_pose: [0.0, 0.0, 0.0]     # [m, m, rad] where the odom frame starts in world_frame
    robot_name: ''                    # '' = the namespace without '/'
    world_frame: map                  # frame of goals, plan and /fleet/states
    cmd_vel_stamped: true             # TwistStamped (Turtlebot3 on Jazzy); false: Twist
