<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>gnn_rl_nav</name>
  <version>0.1.0</version>
  <description>
    Decentralized multi-robot navigation for Turtlebot3 fleets: a shared PPO-trained GCN policy
    generates a path, an artificial potential field and a Lagrangian refinement make it safe,
    and a follower turns it into cmd_vel (Bi et al., Biomimetics 2025).
  </description>
  <maintainer email="dev@gnn-rl-nav.invalid">gnn_rl_nav developers</maintainer>
  <license>Apache-2.0</license>

  <!-- the refinement's C kernels (gnn_rl_nav/core/refine/_ckernels.c; optional: without a
       compiler and the Python headers the build leaves them out and the numpy kernels run) -->
  <build_depend>python3-dev</build_depend>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- the exported policy's runtime and the ipopt refinement (these rosdep keys install them
       with pip); DAQP, the QP solver of the default sqp refinement, has no rosdep key:
       requirements-robot.txt installs it (without it the node refuses to configure and names
       the package) -->
  <exec_depend>python3-onnxruntime-pip</exec_depend>
  <exec_depend>casadi-pip</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>

  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
