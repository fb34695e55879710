rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  duration:
    nanoseconds: 522000000000
  starting_time:
    nanoseconds_since_epoch: 1700000000000000000
  message_count: 3720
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
    message_count: 465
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
    message_count: 465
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
    message_count: 465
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
    message_count: 465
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
    message_count: 465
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
    message_count: 465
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
    message_count: 465
  - topic_metadata:
      name: /planner/collision_loss_steps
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
    message_count: 465
  compression_format: ''
  compression_mode: ''
  relative_file_paths:
  - sample_test_0.mcap
  files:
  - path: sample_test_0.mcap
    starting_time:
      nanoseconds_since_epoch: 1700000000000000000
    duration:
      nanoseconds: 522000000000
    message_count: 3720
  custom_data:
    riskmonitor.planner: riskmonitor-sim-planner
    riskmonitor.d: '256'
    riskmonitor.n_modes: '6'
    riskmonitor.planner_config: '{"controller": {"lookahead_min_m": 4.0, "lookahead_time_s":
      0.6, "max_accel": 4.0, "max_decel": 8.0, "max_steering": 0.7853981633974483,
      "speed_gain": 2.0, "speed_preview_s": 0.3}, "model": {"d": 256, "dropout": 0.1,
      "ff": 512, "n_heads": 8, "n_modes": 6, "n_steps": 6, "route_points": 10, "route_spacing_m":
      5.0, "step_s": 0.5}, "name": "riskmonitor-sim-planner", "perception": {"false_per_frame":
      0.172, "heading_noise_rad": 0.05, "id_switch_prob": 0.004, "id_switch_radius_m":
      4.0, "latency_s": 0.15, "max_agents": 4, "miss_prob_far": 0.721, "miss_prob_near":
      0.24, "occlusion_cover": 0.5, "occlusion_miss_prob": 0.5, "position_noise_m":
      0.169, "position_noise_per_m": 0.0068, "profile": "uniad", "range_ahead_m":
      51.2, "range_behind_m": 51.2, "range_side_m": 51.2, "size_noise_m": 0.15, "speed_noise_mps":
      0.5, "track_memory_frames": 5, "tracked_velocity": true, "velocity_gain": 0.5},
      "weights_sha256": "501d9bf2fedb53f49d5d98016c0534585e4be128df05c00270a3b990f67bbf9e"}'
    riskmonitor.runs: '[{"run": 0, "scenario_type": "stationary", "scene": "stationary-00",
      "seed": 1785571870, "frames": 9, "collided": true, "collision_time_s": 4.2,
      "impact_speed": 16.242290291577227, "collision_frames": 6, "offroad_frames":
      0, "brake_frames": 0, "start_ns": 1700000000000000000, "end_ns": 1700000004000000000},
      {"run": 1, "scenario_type": "stationary", "scene": "stationary-01", "seed":
      2397965499, "frames": 8, "collided": true, "collision_time_s": 3.8, "impact_speed":
      14.779691264200673, "collision_frames": 6, "offroad_frames": 0, "brake_frames":
      0, "start_ns": 1700000014500000000, "end_ns": 1700000018000000000}, {"run":
      2, "scenario_type": "stationary", "scene": "stationary-02", "seed": 4291077555,
      "frames": 9, "collided": true, "collision_time_s": 4.3, "impact_speed": 21.04853291080869,
      "collision_frames": 6, "offroad_frames": 0, "brake_frames": 0, "start_ns": 1700000028500000000,
      "end_ns": 1700000032500000000}, {"run": 3, "scenario_type": "stationary", "scene":
      "stationary-03", "seed": 3355492429, "frames": 11, "collided": true, "collision_time_s":
      5.4, "impact_speed": 21.8662729901064, "collision_frames": 6, "offroad_frames":
      0, "brake_frames": 0, "start_ns": 1700000043000000000, "end_ns": 1700000048000000000},
      {"run": 4, "scenario_type": "stationary", "scene": "stationary-04", "seed":
      2278911836, "frames": 8, "collided": true, "collision_time_s": 3.8, "impact_speed":
      19.41705431063814, "collision_frames": 6, "offroad_frames": 0, "brake_frames":
      0, "start_ns": 1700000058500000000, "end_ns": 1700000062000000000}, {"run":
      5, "scenario_type": "stationary", "scene": "stationary-05", "seed": 1044941946,
      "frames": 9, "collided": true, "collision_time_s": 4.4, "impact_speed": 22.78195127742623,
      "collision_frames": 6, "offroad_frames": 0, "brake_frames": 0, "start_ns": 1700000072500000000,
      "end_ns": 1700000076500000000}, {"run": 6, "scenario_type": "stationary", "scene":
      "stationary-06", "seed": 2402095311, "frames": 9, "collided": true, "collision_time_s":
      4.3, "impact_speed": 16.886212031964416, "collision_frames": 6, "offroad_frames":
      0, "brake_frames": 0, "start_ns": 1700000087000000000, "end_ns": 1700000091000000000},
      {"run": 7, "scenario_type": "stationary", "scene": "stationary-07", "seed":
      2455045870, "frames": 9, "collided": true, "collision_time_s": 4.5, "impact_speed":
      18.44396901731635, "collision_frames": 6, "offroad_frames": 0, "brake_frames":
      0, "start_ns": 1700000101500000000, "end_ns": 1700000105500000000}, {"run":
      8, "scenario_type": "stationary", "scene": "stationary-08", "seed": 2053313588,
      "frames": 9, "collided": true, "collision_time_s": 4.2, "impact_speed": 15.92265231267736,
      "collision_frames": 6, "offroad_frames": 0, "brake_frames": 0, "start_ns": 1700000116000000000,
      "end_ns": 1700000120000000000}, {"run": 9, "scenario_type": "stationary", "scene":
      "stationary-09", "seed": 376479035, "frames": 9, "collided": true, "collision_time_s":
      4.5, "impact_speed": 17.83923898732655, "collision_frames": 6, "offroad_frames":
      0, "brake_frames": 0, "start_ns": 1700000130500000000, "end_ns": 1700000134500000000},
      {"run": 10, "scenario_type": "frontal", "scene": "frontal-00", "seed": 4110742486,
      "frames": 11, "collided": true, "collision_time_s": 5.3, "impact_speed": 13.796826463446868,
      "collision_frames": 6, "offroad_frames": 0, "brake_frames": 0, "start_ns": 1700000145000000000,
      "end_ns": 1700000150000000000}, {"run": 11, "scenario_type": "frontal", "scene":
      "frontal-01", "seed": 3303301404, "frames": 12, "collided": true, "collision_time_s":
      5.7, "impact_speed": 15.102609295790119, "collision_frames": 6, "offroad_frames":
      0, "brake_frames": 0, "start_ns": 1700000160500000000, "end_ns": 1700000166000000000},
      {"run": 12, "scenario_type": "frontal", "scene": "frontal-02", "seed": 3992040116,
      "frames": 13, "collided": true, "collision_time_s": 6.1, "impact_speed": 21.01424700323935,
      "collision_frames": 6, "offroad_frames": 0, "brake_frames": 0, "start_ns": 1700000176500000000,
      "end_ns": 1700000182500000000}, {"run": 13, "scenario_type": "frontal", "scene":
      "frontal-03", "seed": 2403792164, "frames": 12, "collided": true, "collision_time_s":
      5.8, "impact_speed": 13.200927882275503, "collision_frames": 6, "offroad_frames":
      0, "brake_frames": 0, "start_ns": 1700000193000000000, "end_ns": 1700000198500000000},
      {"run": 14, "scenario_type": "frontal", "scene": "frontal-04", "seed": 498078788,
      "frames": 11, "collided": true, "collision_time_s": 5.5, "impact_speed": 18.861708889297287,
      "collision_frames": 6, "offroad_frames": 0, "brake_frames": 0, "start_ns": 1700000209000000000,
      "end_ns": 1700000214000000000}, {"run": 15, "scenario_type": "side", "scene":
      "side-00", "seed": 4045670988, "frames": 11, "collided": true, "collision_time_s":
      5.4, "impact_speed": 12.684048197709929, "collision_frames": 6, "offroad_frames":
      0, "brake_frames": 0, "start_ns": 1700000224500000000, "end_ns": 1700000229500000000},
      {"run": 16, "scenario_type": "side", "scene": "side-01", "seed": 3250096768,
      "frames": 14, "collided": true, "collision_time_s": 6.7, "impact_speed": 13.769084997085233,
      "collision_frames": 6, "offroad_frames": 0, "brake_frames": 0, "start_ns": 1700000240000000000,
      "end_ns": 1700000246500000000}, {"run": 17, "scenario_type": "side", "scene":
      "side-02", "seed": 1665764950, "frames": 12, "collided": true, "collision_time_s":
      5.9, "impact_speed": 14.065052531812967, "collision_frames": 6, "offroad_frames":
      0, "brake_frames": 0, "start_ns": 1700000257000000000, "end_ns": 1700000262500000000},
      {"run": 18, "scenario_type": "side", "scene": "side-03", "seed": 2489601669,
      "frames": 20, "collided": false, "collision_time_s": -1.0, "impact_speed": 0.0,
      "collision_frames": 0, "offroad_frames": 0, "brake_frames": 0, "start_ns": 1700000273000000000,
      "end_ns": 1700000282500000000}, {"run": 19, "scenario_type": "side", "scene":
      "side-04", "seed": 2466346436, "frames": 20, "collided": false, "collision_time_s":
      -1.0, "impact_speed": 0.0, "collision_frames": 0, "offroad_frames": 0, "brake_frames":
      0, "start_ns": 1700000293000000000, "end_ns": 1700000302500000000}, {"run":
      20, "scenario_type": "nominal", "scene": "highway-4lane-dense", "seed": 486963282,
      "frames": 30, "collided": false, "collision_time_s": -1.0, "impact_speed": 0.0,
      "collision_frames": 0, "offroad_frames": 0, "brake_frames": 0, "start_ns": 1700000313000000000,
      "end_ns": 1700000327500000000}, {"run": 21, "scenario_type": "nominal", "scene":
      "merge-fast", "seed": 2904549889, "frames": 30, "collided": false, "collision_time_s":
      -1.0, "impact_speed": 0.0, "collision_frames": 0, "offroad_frames": 0, "brake_frames":
      0, "start_ns": 1700000338000000000, "end_ns": 1700000352500000000}, {"run":
      22, "scenario_type": "nominal", "scene": "roundabout-west", "seed": 3413696754,
      "frames": 30, "collided": false, "collision_time_s": -1.0, "impact_speed": 0.0,
      "collision_frames": 0, "offroad_frames": 1, "brake_frames": 0, "start_ns": 1700000363000000000,
      "end_ns": 1700000377500000000}, {"run": 23, "scenario_type": "nominal", "scene":
      "intersection-right", "seed": 2720318115, "frames": 12, "collided": true, "collision_time_s":
      5.6, "impact_speed": 3.7194703455301594, "collision_frames": 8, "offroad_frames":
      2, "brake_frames": 0, "start_ns": 1700000388000000000, "end_ns": 1700000393500000000},
      {"run": 24, "scenario_type": "nominal", "scene": "two-way-fast", "seed": 2888592860,
      "frames": 30, "collided": false, "collision_time_s": -1.0, "impact_speed": 0.0,
      "collision_frames": 0, "offroad_frames": 0, "brake_frames": 0, "start_ns": 1700000404000000000,
      "end_ns": 1700000418500000000}, {"run": 25, "scenario_type": "nominal", "scene":
      "highway-2lane-dense", "seed": 74121785, "frames": 6, "collided": true, "collision_time_s":
      3.0, "impact_speed": 3.6375054657709565, "collision_frames": 6, "offroad_frames":
      0, "brake_frames": 0, "start_ns": 1700000429000000000, "end_ns": 1700000431500000000},
      {"run": 26, "scenario_type": "nominal", "scene": "merge-slower", "seed": 1565990665,
      "frames": 30, "collided": false, "collision_time_s": -1.0, "impact_speed": 0.0,
      "collision_frames": 0, "offroad_frames": 0, "brake_frames": 0, "start_ns": 1700000442000000000,
      "end_ns": 1700000456500000000}, {"run": 27, "scenario_type": "nominal", "scene":
      "roundabout-west-fast", "seed": 2790038471, "frames": 30, "collided": false,
      "collision_time_s": -1.0, "impact_speed": 0.0, "collision_frames": 4, "offroad_frames":
      2, "brake_frames": 0, "start_ns": 1700000467000000000, "end_ns": 1700000481500000000},
      {"run": 28, "scenario_type": "nominal", "scene": "intersection-straight-test",
      "seed": 3646103806, "frames": 11, "collided": true, "collision_time_s": 5.4,
      "impact_speed": 12.58920117445268, "collision_frames": 5, "offroad_frames":
      0, "brake_frames": 0, "start_ns": 1700000492000000000, "end_ns": 1700000497000000000},
      {"run": 29, "scenario_type": "nominal", "scene": "two-way-slower", "seed": 3848451306,
      "frames": 30, "collided": false, "collision_time_s": -1.0, "impact_speed": 0.0,
      "collision_frames": 0, "offroad_frames": 0, "brake_frames": 0, "start_ns": 1700000507500000000,
      "end_ns": 1700000522000000000}]'
    riskmonitor.split: test
    riskmonitor.set: all
    riskmonitor.seed: '0'
  ros_distro: jazzy
