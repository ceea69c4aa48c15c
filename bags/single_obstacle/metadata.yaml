rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data:
    gnn_rl_nav: "{\"world\":{\"name\":\"single\",\"map_size\":[8.0,8.0],\"robots\"\
      :[{\"name\":\"tb3_0\",\"start\":[2.0,4.0,0.0],\"goal\":[6.0,4.0]}],\"circles\"\
      :[[4.0,4.0,0.3]],\"boxes\":[]},\"world_file\":\"/work/main/config/worlds/single.yaml\"\
      ,\"method\":\"gnn-rl-apf-lagrangian\",\"policy\":\"gnn-rl-apf.pt\",\"policy_sha256\"\
      :\"ff46796e5cb533db51d75e4a0ecef66c60db93a10b7513b2e0146fe25f7c6c3b\",\"navigator_params\"\
      :{\"method\":\"gnn-rl-apf-lagrangian\",\"robot_model\":\"burger\"},\"robots\"\
      :[{\"name\":\"tb3_0\",\"initial_pose\":[2.0,4.0,0.0],\"goal\":[6.0,4.0]}],\"\
      commands\":[\"/work/main/.venv/bin/fake_robot --ros-args -r __node:=fake_world
      -p mode:=sim -p world:=/work/main/config/worlds/single.yaml -p send_goals:=false
      -p robot_model:=burger\",\"/work/main/.venv/bin/navigator --ros-args -r __ns:=/tb3_0
      --params-file /work/main/config/navigator.yaml -p 'initial_pose:=[2.0,4.0,0.0]'
      -p method:=gnn-rl-apf-lagrangian -p policy:=/work/main/gnn_rl_nav/policies/gnn-rl-apf.pt
      -p robot_model:=burger\"],\"recorded_unix_s\":1798099788.813}"
  duration:
    nanoseconds: 19964599557
  files:
  - duration:
      nanoseconds: 19964599557
    message_count: 1502
    path: single_obstacle.mcap
    starting_time:
      nanoseconds_since_epoch: 1798099789073084501
  message_count: 1502
  relative_file_paths:
  - single_obstacle.mcap
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 1798099789073084501
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 100
    topic_metadata:
      name: /tb3_0/scan
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: volatile
        history: unknown
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: best_effort
      serialization_format: cdr
      type: sensor_msgs/msg/LaserScan
      type_description_hash: 
        RIHS01_64c191398013af96509d518dac71d5164f9382553fce5c1f8cca5be7924bd828
  - message_count: 400
    topic_metadata:
      name: /tb3_0/odom
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: volatile
        history: unknown
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: nav_msgs/msg/Odometry
      type_description_hash: 
        RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0
  - message_count: 194
    topic_metadata:
      name: /tb3_0/cmd_vel
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: volatile
        history: unknown
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: geometry_msgs/msg/TwistStamped
      type_description_hash: 
        RIHS01_5f0fcd4f81d5d06ad9b4c4c63e3ea51b82d6ae4d0558f1d475229b1121db6f64
  - message_count: 1
    topic_metadata:
      name: /tb3_0/goal_pose
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: transient_local
        history: unknown
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: geometry_msgs/msg/PoseStamped
      type_description_hash: 
        RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8
  - message_count: 194
    topic_metadata:
      name: /tb3_0/plan
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: volatile
        history: unknown
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: nav_msgs/msg/Path
      type_description_hash: 
        RIHS01_1957a5bb3cee5da65c4e52e52b65a93df227efce4c20f8458b36e73066ca334b
  - message_count: 206
    topic_metadata:
      name: /tb3_0/navigator/status
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: volatile
        history: unknown
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: std_msgs/msg/String
      type_description_hash: 
        RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18
  - message_count: 206
    topic_metadata:
      name: /fleet/states
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: volatile
        history: unknown
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: nav_msgs/msg/Odometry
      type_description_hash: 
        RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0
  - message_count: 201
    topic_metadata:
      name: /fake_world/status
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: volatile
        history: unknown
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: std_msgs/msg/String
      type_description_hash: 
        RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18
  version: 9
