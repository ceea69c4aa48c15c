# Parameters of the gnn_rl_nav navigator node (gnn_rl_nav/ros/navigator_node.py).
# Keyed /** so one file serves every robot namespace (/tb3_0/navigator, /tb3_1/navigator, ...).
# Per-robot values (initial_pose, robot_name) go on the command line or in the launch file.
# A name here that the node does not declare refuses start-up (a misspelling names the nearest).
# Floating-point parameters must be written with a decimal point (10.0, not 10): ROS 2
# parameters are typed and an integer is refused for a double.
/**:
  ros__parameters:
    method: gnn-rl-apf-lagrangian     # gnn-rl | gnn-rl-apf | gnn-rl-apf-lagrangian
    policy: ''                        # policy file; '' = the shipped one for the method
    inference: auto                   # onnx (the .onnx beside the policy, no torch) | torch | auto
    k_rep_mode: policy                # policy | scale (k_rep x the policy's) | fixed (k_rep)
    k_rep: 1.0                        # [-] factor (scale) or [m^3] coefficient (fixed)
    r_safe: 0.5                       # [m] APF safety radius R_safe (Eq. 9)
    apf_tangential: 0.5               # [-] clockwise APF term (not in the paper), 0 = off (the paper's APF)
    apf_goal_radius: 0.6              # [m] the APF fades within this of the goal (not in the paper), 0 = off
    apf_max_shift: 0.3                # [m] cap on one path point's APF push (smaller: straighter paths, closer passes)
    apf_predict_s: 1.0                # [s] neighbours push the path from where they will be when the robot gets there (not in the paper), 0 = off
    max_lookahead: 0.8                # [m] the follower steers this far ahead where the line keeps d_safe (gnn-rl-apf-lagrangian; not in the paper), 0.3 = off
    guard_horizon: 0.2                # [s] inside d_safe, no forward speed whose arc this long comes nearer: turn away and drive out (gnn-rl-apf-lagrangian; not in the paper), 0 = off
    detour: true                      # stalled at a remembered wall: plan round it (not in the paper)
    d_safe: 0.0                       # [m] clearance of every refined segment (Eq. 12), from the robot centre: above the radius; 0 = the model's (burger 0.2, waffle / waffle pi 0.315)
    refine_solver: sqp                # sqp (numpy + DAQP) | ipopt (CasADi, reference) | dual
    robot_model: auto                 # auto = $TURTLEBOT3_MODEL (burger if unset) | burger | waffle | waffle_pi | custom (read-only)
    max_lin_vel: 0.0                  # [m/s] 0 = the model's (burger 0.22, waffle pi 0.26)
    max_ang_vel: 0.0                  # [rad/s] 0 = the model's (burger 2.84, waffle pi 1.82)
    robot_radius: 0.0                 # [m] R_s, 0 = the model's (burger 0.105, waffle pi 0.22)
    goal_tolerance: 0.2               # [m] arrival radius
    max_goal_distance: 50.0           # [m] farther goals are refused (and stop the robot)
    stuck_timeout_s: 30.0             # [s] no progress this long: state stuck, robot stopped
    stuck_progress_m: 0.1             # [m] progress = the goal distance shrank this much
    control_rate_hz: 10.0             # [Hz] control tick
    tick_on_scan: true                # also tick as soon as a scan arrives
    sensor_timeout_s: 0.5             # [s] older scan or odometry stops the robot
    scan_memory_s: 0.0                # [s] returns kept where later beams are empty (0: off)
    blind_fault_range: 2.5            # [m] all returns lost after one this near: blind, stop
    require_first_return: true        # an empty scan before the LiDAR's first return: blind, stop
    comm_radius: 3.5                  # [m] neighbours farther away are left out
    max_neighbours: 6                 # K nearest neighbours the policy sees
    fleet_timeout_s: 1.0              # [s] fleet states stamped longer ago (or ahead) are dropped
    fleet_max_rate_hz: 30.0           # [Hz] most fleet states taken per robot name
    fleet_max_names: 256              # most robot names kept (the nearest win)
    fleet_max_speed: 0.6              # [m/s] fleet states moving faster are refused
    phantom_tolerance: 0.3            # [m] neighbours the own scan refutes are ignored; 0 = off
    initial_pose: [0.0, 0.0, 0.0]     # [m, m, rad] where the odom frame starts in world_frame
    robot_name: ''                    # '' = the namespace without '/' (read-only)
    world_frame: map                  # frame of goals, plan and /fleet/states (read-only)
    cmd_vel_stamped: true             # TwistStamped (Turtlebot3 on Jazzy); false: Twist (r/o)
    autostart: true                   # configure + activate at start; false: wait (lifecycle)
    align_goal_heading: false         # at the goal, turn in place to the goal pose's heading
    goal_yaw_tolerance: 0.1           # [rad] heading error counted as aligned
    allow_shared_cmd_vel: false       # another cmd_vel publisher holds the robot (a fault)
    scan_mount: [0.0, 0.0, 0.0]       # [m, m, rad] LiDAR in base frame; burger [-0.032, 0.0, 0.0]
    # pose source (gnn_rl_nav/ros/pose_input.py)
    pose_source: odom                 # odom | localization (fixes correct odometry) (r/o)
    localization_topic: amcl_pose     # PoseWithCovarianceStamped fixes (slam_toolbox: pose)
    localization_input: topic         # topic | tf (world_frame -> tf_base_frame; needs tf2_ros)
    tf_base_frame: base_footprint     # the robot frame in TF (localization_input tf)
    localization_timeout_s: 5.0       # [s] longest motion without a fix before stopping
    max_dead_reckoning_m: 2.0         # [m] longest distance without a fix before stopping
    localization_history_s: 5.0       # [s] odometry kept to place a late fix at its stamp
    use_fix_covariance: true          # blend a fix with the prediction; false: fix replaces
    # operator view (gnn_rl_nav/ros/health_output.py)
    diagnostics_rate_hz: 1.0          # [Hz] /diagnostics; 0 = off (read-only)
    markers_rate_hz: 2.0              # [Hz] navigator/markers for RViz; 0 = off (read-only)
