rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  duration:
    nanoseconds: 195500000000
  starting_time:
    nanoseconds_since_epoch: 1700000000000000000
  message_count: 1344
  topics_with_message_count:
  - topic_metadata:
      name: /planner/plan_token
      type: sensor_msgs/msg/Image
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 10
        reliability: reliable
        durability: volatile
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_d31d41a9a4c4bc8eae9be757b0beed306564f7526c88ea6a4588fb9582527d47
    message_count: 192
  - topic_metadata:
      name: /planner/motion_tokens
      type: sensor_msgs/msg/Image
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 10
        reliability: reliable
        durability: volatile
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_d31d41a9a4c4bc8eae9be757b0beed306564f7526c88ea6a4588fb9582527d47
    message_count: 192
  - topic_metadata:
      name: /planner/collision_loss
      type: sensor_msgs/msg/Image
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 10
        reliability: reliable
        durability: volatile
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_d31d41a9a4c4bc8eae9be757b0beed306564f7526c88ea6a4588fb9582527d47
    message_count: 192
  - topic_metadata:
      name: /planner/plan_waypoints
      type: sensor_msgs/msg/Image
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 10
        reliability: reliable
        durability: volatile
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_d31d41a9a4c4bc8eae9be757b0beed306564f7526c88ea6a4588fb9582527d47
    message_count: 192
  - topic_metadata:
      name: /planner/agent_trajectories
      type: sensor_msgs/msg/Image
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 10
        reliability: reliable
        durability: volatile
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_d31d41a9a4c4bc8eae9be757b0beed306564f7526c88ea6a4588fb9582527d47
    message_count: 192
  - topic_metadata:
      name: /planner/mode_scores
      type: sensor_msgs/msg/Image
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 10
        reliability: reliable
        durability: volatile
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_d31d41a9a4c4bc8eae9be757b0beed306564f7526c88ea6a4588fb9582527d47
    message_count: 192
  - topic_metadata:
      name: /planner/agent_boxes
      type: sensor_msgs/msg/Image
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 10
        reliability: reliable
        durability: volatile
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_d31d41a9a4c4bc8eae9be757b0beed306564f7526c88ea6a4588fb9582527d47
    message_count: 192
  compression_format: ''
  compression_mode: ''
  relative_file_paths:
  - sample_test_0.mcap
  files:
  - path: sample_test_0.mcap
    starting_time:
      nanoseconds_since_epoch: 1700000000000000000
    duration:
      nanoseconds: 195500000000
    message_count: 1344
  custom_data:
    riskmonitor.planner: riskmonitor-sim-planner
    riskmonitor.d: '256'
    riskmonitor.n_modes: '6'
    riskmonitor.planner_config: '{"controller": {"lookahead_min_m": 4.0, "lookahead_time_s":
      0.6, "max_accel": 4.0, "max_decel": 8.0, "max_steering": 0.7853981633974483,
      "speed_gain": 2.0, "speed_preview_s": 0.3}, "model": {"d": 256, "dropout": 0.1,
      "ff": 512, "n_heads": 8, "n_modes": 6, "n_steps": 6, "route_points": 10, "route_spacing_m":
      5.0, "step_s": 0.5}, "name": "riskmonitor-sim-planner", "perception": {"false_per_frame":
      0.15, "heading_noise_rad": 0.05, "latency_s": 0.15, "max_agents": 4, "miss_prob_far":
      0.25, "miss_prob_near": 0.03, "position_noise_m": 0.25, "position_noise_per_m":
      0.01, "range_ahead_m": 80.0, "range_behind_m": 30.0, "range_side_m": 40.0, "size_noise_m":
      0.15, "speed_noise_mps": 0.5}, "weights_sha256": "d650b6b82dddb1b9078a37bb9557a20d6d3cb59ef3922029120ba33fd855d769"}'
    riskmonitor.runs: '[{"run": 0, "scenario_type": "stationary", "scene": "stationary-2lane-obstacle-23",
      "seed": 1785571870, "frames": 9, "collided": true, "collision_time_s": 4.1,
      "impact_speed": 20.23722539626032, "collision_frames": 0, "offroad_frames":
      0, "brake_frames": 0, "start_ns": 1700000000000000000, "end_ns": 1700000004000000000},
      {"run": 1, "scenario_type": "stationary", "scene": "stationary-3lane-traffic-30",
      "seed": 2397965499, "frames": 11, "collided": true, "collision_time_s": 5.5,
      "impact_speed": 19.010691983692784, "collision_frames": 6, "offroad_frames":
      0, "brake_frames": 0, "start_ns": 1700000014500000000, "end_ns": 1700000019500000000},
      {"run": 2, "scenario_type": "frontal", "scene": "frontal-18-22", "seed": 4291077555,
      "frames": 8, "collided": true, "collision_time_s": 3.8, "impact_speed": 37.12005741877495,
      "collision_frames": 6, "offroad_frames": 0, "brake_frames": 0, "start_ns": 1700000030000000000,
      "end_ns": 1700000033500000000}, {"run": 3, "scenario_type": "frontal", "scene":
      "frontal-27-15", "seed": 3355492429, "frames": 10, "collided": true, "collision_time_s":
      4.6, "impact_speed": 35.85034429136317, "collision_frames": 0, "offroad_frames":
      0, "brake_frames": 0, "start_ns": 1700000044000000000, "end_ns": 1700000048500000000},
      {"run": 4, "scenario_type": "side", "scene": "side-left-12-8", "seed": 2278911836,
      "frames": 15, "collided": true, "collision_time_s": 7.2, "impact_speed": 12.451660678893298,
      "collision_frames": 6, "offroad_frames": 0, "brake_frames": 0, "start_ns": 1700000059000000000,
      "end_ns": 1700000066000000000}, {"run": 5, "scenario_type": "side", "scene":
      "side-right-8-11", "seed": 1044941946, "frames": 11, "collided": true, "collision_time_s":
      5.1, "impact_speed": 14.196769524305486, "collision_frames": 7, "offroad_frames":
      0, "brake_frames": 0, "start_ns": 1700000076500000000, "end_ns": 1700000081500000000},
      {"run": 6, "scenario_type": "nominal", "scene": "highway-4lane-dense", "seed":
      2402095311, "frames": 8, "collided": true, "collision_time_s": 4.0, "impact_speed":
      7.964612475888253, "collision_frames": 6, "offroad_frames": 0, "brake_frames":
      0, "start_ns": 1700000092000000000, "end_ns": 1700000095500000000}, {"run":
      7, "scenario_type": "nominal", "scene": "merge-fast", "seed": 2455045870, "frames":
      30, "collided": false, "collision_time_s": -1.0, "impact_speed": 0.0, "collision_frames":
      0, "offroad_frames": 0, "brake_frames": 0, "start_ns": 1700000106000000000,
      "end_ns": 1700000120500000000}, {"run": 8, "scenario_type": "nominal", "scene":
      "roundabout-west", "seed": 2053313588, "frames": 30, "collided": false, "collision_time_s":
      -1.0, "impact_speed": 0.0, "collision_frames": 0, "offroad_frames": 2, "brake_frames":
      0, "start_ns": 1700000131000000000, "end_ns": 1700000145500000000}, {"run":
      9, "scenario_type": "nominal", "scene": "intersection-right", "seed": 376479035,
      "frames": 30, "collided": false, "collision_time_s": -1.0, "impact_speed": 0.0,
      "collision_frames": 1, "offroad_frames": 2, "brake_frames": 0, "start_ns": 1700000156000000000,
      "end_ns": 1700000170500000000}, {"run": 10, "scenario_type": "nominal", "scene":
      "two-way-fast", "seed": 4110742486, "frames": 30, "collided": false, "collision_time_s":
      -1.0, "impact_speed": 0.0, "collision_frames": 0, "offroad_frames": 0, "brake_frames":
      0, "start_ns": 1700000181000000000, "end_ns": 1700000195500000000}]'
    riskmonitor.split: test
    riskmonitor.set: all
    riskmonitor.seed: '0'
  ros_distro: jazzy
