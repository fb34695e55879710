rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  duration:
    nanoseconds: 1017000000000
  starting_time:
    nanoseconds_since_epoch: 1700000000000000000
  message_count: 7160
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
    message_count: 895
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
    message_count: 895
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
    message_count: 895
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
    message_count: 895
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
    message_count: 895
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
    message_count: 895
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
    message_count: 895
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
    message_count: 895
  compression_format: ''
  compression_mode: ''
  relative_file_paths:
  - sample_train_0.mcap
  files:
  - path: sample_train_0.mcap
    starting_time:
      nanoseconds_since_epoch: 1700000000000000000
    duration:
      nanoseconds: 1017000000000
    message_count: 7160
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
    riskmonitor.runs: '[{"run": 0, "scenario_type": "stationary", "scene": "stationary-15",
      "seed": 1085013212, "frames": 9, "collided": true, "collision_time_s": 4.3,
      "impact_speed": 23.098614359695002, "collision_frames": 6, "offroad_frames":
      0, "brake_frames": 0, "start_ns": 1700000000000000000, "end_ns": 1700000004000000000},
      {"run": 1, "scenario_type": "stationary", "scene": "stationary-16", "seed":
      3986029832, "frames": 10, "collided": true, "collision_time_s": 4.6, "impact_speed":
      18.16344841463122, "collision_frames": 6, "offroad_frames": 0, "brake_frames":
      0, "start_ns": 1700000014500000000, "end_ns": 1700000019000000000}, {"run":
      2, "scenario_type": "stationary", "scene": "stationary-17", "seed": 1270160001,
      "frames": 9, "collided": true, "collision_time_s": 4.4, "impact_speed": 16.158246560468765,
      "collision_frames": 6, "offroad_frames": 0, "brake_frames": 0, "start_ns": 1700000029500000000,
      "end_ns": 1700000033500000000}, {"run": 3, "scenario_type": "stationary", "scene":
      "stationary-18", "seed": 352160367, "frames": 8, "collided": true, "collision_time_s":
      4.0, "impact_speed": 15.93905190107422, "collision_frames": 6, "offroad_frames":
      0, "brake_frames": 0, "start_ns": 1700000044000000000, "end_ns": 1700000047500000000},
      {"run": 4, "scenario_type": "stationary", "scene": "stationary-19", "seed":
      2505102203, "frames": 10, "collided": true, "collision_time_s": 5.0, "impact_speed":
      21.412418393820666, "collision_frames": 6, "offroad_frames": 0, "brake_frames":
      0, "start_ns": 1700000058000000000, "end_ns": 1700000062500000000}, {"run":
      5, "scenario_type": "stationary", "scene": "stationary-20", "seed": 1268521104,
      "frames": 8, "collided": true, "collision_time_s": 3.9, "impact_speed": 18.416455923421523,
      "collision_frames": 6, "offroad_frames": 0, "brake_frames": 0, "start_ns": 1700000073000000000,
      "end_ns": 1700000076500000000}, {"run": 6, "scenario_type": "stationary", "scene":
      "stationary-21", "seed": 207824712, "frames": 10, "collided": true, "collision_time_s":
      4.8, "impact_speed": 13.948362820037726, "collision_frames": 6, "offroad_frames":
      0, "brake_frames": 0, "start_ns": 1700000087000000000, "end_ns": 1700000091500000000},
      {"run": 7, "scenario_type": "stationary", "scene": "stationary-22", "seed":
      3014538707, "frames": 10, "collided": true, "collision_time_s": 4.7, "impact_speed":
      17.46085166560906, "collision_frames": 6, "offroad_frames": 0, "brake_frames":
      0, "start_ns": 1700000102000000000, "end_ns": 1700000106500000000}, {"run":
      8, "scenario_type": "stationary", "scene": "stationary-23", "seed": 113072221,
      "frames": 11, "collided": true, "collision_time_s": 5.1, "impact_speed": 20.436212753223558,
      "collision_frames": 5, "offroad_frames": 0, "brake_frames": 0, "start_ns": 1700000117000000000,
      "end_ns": 1700000122000000000}, {"run": 9, "scenario_type": "stationary", "scene":
      "stationary-24", "seed": 206606709, "frames": 10, "collided": true, "collision_time_s":
      4.7, "impact_speed": 22.54451052524975, "collision_frames": 6, "offroad_frames":
      0, "brake_frames": 0, "start_ns": 1700000132500000000, "end_ns": 1700000137000000000},
      {"run": 10, "scenario_type": "frontal", "scene": "frontal-08", "seed": 1590501032,
      "frames": 12, "collided": true, "collision_time_s": 5.7, "impact_speed": 16.787917770007887,
      "collision_frames": 6, "offroad_frames": 0, "brake_frames": 0, "start_ns": 1700000147500000000,
      "end_ns": 1700000153000000000}, {"run": 11, "scenario_type": "frontal", "scene":
      "frontal-09", "seed": 2755400648, "frames": 11, "collided": true, "collision_time_s":
      5.2, "impact_speed": 16.186300868802956, "collision_frames": 6, "offroad_frames":
      0, "brake_frames": 0, "start_ns": 1700000163500000000, "end_ns": 1700000168500000000},
      {"run": 12, "scenario_type": "frontal", "scene": "frontal-10", "seed": 559313020,
      "frames": 10, "collided": true, "collision_time_s": 5.0, "impact_speed": 14.78337201343447,
      "collision_frames": 6, "offroad_frames": 0, "brake_frames": 0, "start_ns": 1700000179000000000,
      "end_ns": 1700000183500000000}, {"run": 13, "scenario_type": "frontal", "scene":
      "frontal-11", "seed": 9192602, "frames": 12, "collided": true, "collision_time_s":
      6.0, "impact_speed": 16.57673693643195, "collision_frames": 6, "offroad_frames":
      0, "brake_frames": 0, "start_ns": 1700000194000000000, "end_ns": 1700000199500000000},
      {"run": 14, "scenario_type": "frontal", "scene": "frontal-12", "seed": 1738392871,
      "frames": 12, "collided": true, "collision_time_s": 5.9, "impact_speed": 17.15354002261788,
      "collision_frames": 6, "offroad_frames": 0, "brake_frames": 0, "start_ns": 1700000210000000000,
      "end_ns": 1700000215500000000}, {"run": 15, "scenario_type": "frontal", "scene":
      "frontal-13", "seed": 2879356419, "frames": 11, "collided": true, "collision_time_s":
      5.5, "impact_speed": 14.111404681111976, "collision_frames": 6, "offroad_frames":
      0, "brake_frames": 0, "start_ns": 1700000226000000000, "end_ns": 1700000231000000000},
      {"run": 16, "scenario_type": "side", "scene": "side-08", "seed": 434272990,
      "frames": 13, "collided": true, "collision_time_s": 6.5, "impact_speed": 15.589127222090097,
      "collision_frames": 6, "offroad_frames": 0, "brake_frames": 0, "start_ns": 1700000241500000000,
      "end_ns": 1700000247500000000}, {"run": 17, "scenario_type": "side", "scene":
      "side-09", "seed": 488588382, "frames": 11, "collided": true, "collision_time_s":
      5.5, "impact_speed": 16.07358325891572, "collision_frames": 6, "offroad_frames":
      0, "brake_frames": 0, "start_ns": 1700000258000000000, "end_ns": 1700000263000000000},
      {"run": 18, "scenario_type": "side", "scene": "side-10", "seed": 3684004624,
      "frames": 13, "collided": true, "collision_time_s": 6.5, "impact_speed": 15.220824408094115,
      "collision_frames": 6, "offroad_frames": 0, "brake_frames": 0, "start_ns": 1700000273500000000,
      "end_ns": 1700000279500000000}, {"run": 19, "scenario_type": "side", "scene":
      "side-11", "seed": 2123211064, "frames": 11, "collided": true, "collision_time_s":
      5.3, "impact_speed": 12.411225388098305, "collision_frames": 6, "offroad_frames":
      0, "brake_frames": 0, "start_ns": 1700000290000000000, "end_ns": 1700000295000000000},
      {"run": 20, "scenario_type": "side", "scene": "side-12", "seed": 3528487315,
      "frames": 11, "collided": true, "collision_time_s": 5.4, "impact_speed": 17.724675519459737,
      "collision_frames": 6, "offroad_frames": 0, "brake_frames": 0, "start_ns": 1700000305500000000,
      "end_ns": 1700000310500000000}, {"run": 21, "scenario_type": "side", "scene":
      "side-13", "seed": 1353457224, "frames": 11, "collided": true, "collision_time_s":
      5.4, "impact_speed": 14.027003058735653, "collision_frames": 6, "offroad_frames":
      0, "brake_frames": 0, "start_ns": 1700000321000000000, "end_ns": 1700000326000000000},
      {"run": 22, "scenario_type": "nominal", "scene": "highway-3lane", "seed": 1883480489,
      "frames": 30, "collided": false, "collision_time_s": -1.0, "impact_speed": 0.0,
      "collision_frames": 0, "offroad_frames": 0, "brake_frames": 0, "start_ns": 1700000336500000000,
      "end_ns": 1700000351000000000}, {"run": 23, "scenario_type": "nominal", "scene":
      "merge", "seed": 3805202513, "frames": 30, "collided": false, "collision_time_s":
      -1.0, "impact_speed": 0.0, "collision_frames": 0, "offroad_frames": 0, "brake_frames":
      0, "start_ns": 1700000361500000000, "end_ns": 1700000376000000000}, {"run":
      24, "scenario_type": "nominal", "scene": "roundabout-north", "seed": 2147139090,
      "frames": 30, "collided": false, "collision_time_s": -1.0, "impact_speed": 0.0,
      "collision_frames": 0, "offroad_frames": 2, "brake_frames": 0, "start_ns": 1700000386500000000,
      "end_ns": 1700000401000000000}, {"run": 25, "scenario_type": "nominal", "scene":
      "intersection-left", "seed": 2935756993, "frames": 30, "collided": false, "collision_time_s":
      -1.0, "impact_speed": 0.0, "collision_frames": 3, "offroad_frames": 0, "brake_frames":
      0, "start_ns": 1700000411500000000, "end_ns": 1700000426000000000}, {"run":
      26, "scenario_type": "nominal", "scene": "two-way", "seed": 1382675420, "frames":
      30, "collided": false, "collision_time_s": -1.0, "impact_speed": 0.0, "collision_frames":
      0, "offroad_frames": 0, "brake_frames": 0, "start_ns": 1700000436500000000,
      "end_ns": 1700000451000000000}, {"run": 27, "scenario_type": "nominal", "scene":
      "intersection-straight-busy", "seed": 894011314, "frames": 30, "collided": false,
      "collision_time_s": -1.0, "impact_speed": 0.0, "collision_frames": 0, "offroad_frames":
      0, "brake_frames": 0, "start_ns": 1700000461500000000, "end_ns": 1700000476000000000},
      {"run": 28, "scenario_type": "nominal", "scene": "intersection-right-quiet",
      "seed": 2784999125, "frames": 30, "collided": false, "collision_time_s": -1.0,
      "impact_speed": 0.0, "collision_frames": 0, "offroad_frames": 2, "brake_frames":
      0, "start_ns": 1700000486500000000, "end_ns": 1700000501000000000}, {"run":
      29, "scenario_type": "stationary", "scene": "stationary-15", "seed": 3242269374,
      "frames": 9, "collided": true, "collision_time_s": 4.4, "impact_speed": 23.020018848694356,
      "collision_frames": 6, "offroad_frames": 0, "brake_frames": 0, "start_ns": 1700000511500000000,
      "end_ns": 1700000515500000000}, {"run": 30, "scenario_type": "stationary", "scene":
      "stationary-16", "seed": 320517729, "frames": 8, "collided": true, "collision_time_s":
      3.6, "impact_speed": 19.07914319464377, "collision_frames": 6, "offroad_frames":
      0, "brake_frames": 0, "start_ns": 1700000526000000000, "end_ns": 1700000529500000000},
      {"run": 31, "scenario_type": "stationary", "scene": "stationary-17", "seed":
      543153329, "frames": 9, "collided": true, "collision_time_s": 4.1, "impact_speed":
      15.823684061796056, "collision_frames": 6, "offroad_frames": 0, "brake_frames":
      0, "start_ns": 1700000540000000000, "end_ns": 1700000544000000000}, {"run":
      32, "scenario_type": "stationary", "scene": "stationary-18", "seed": 3282334906,
      "frames": 8, "collided": true, "collision_time_s": 3.9, "impact_speed": 16.04064321639217,
      "collision_frames": 6, "offroad_frames": 0, "brake_frames": 0, "start_ns": 1700000554500000000,
      "end_ns": 1700000558000000000}, {"run": 33, "scenario_type": "stationary", "scene":
      "stationary-19", "seed": 3774482905, "frames": 11, "collided": true, "collision_time_s":
      5.1, "impact_speed": 21.44763083587467, "collision_frames": 7, "offroad_frames":
      0, "brake_frames": 0, "start_ns": 1700000568500000000, "end_ns": 1700000573500000000},
      {"run": 34, "scenario_type": "stationary", "scene": "stationary-20", "seed":
      3764141424, "frames": 10, "collided": true, "collision_time_s": 4.6, "impact_speed":
      17.706751287450246, "collision_frames": 7, "offroad_frames": 0, "brake_frames":
      0, "start_ns": 1700000584000000000, "end_ns": 1700000588500000000}, {"run":
      35, "scenario_type": "stationary", "scene": "stationary-21", "seed": 1335197024,
      "frames": 10, "collided": true, "collision_time_s": 4.7, "impact_speed": 14.464029662517762,
      "collision_frames": 6, "offroad_frames": 0, "brake_frames": 0, "start_ns": 1700000599000000000,
      "end_ns": 1700000603500000000}, {"run": 36, "scenario_type": "stationary", "scene":
      "stationary-22", "seed": 4193333912, "frames": 8, "collided": true, "collision_time_s":
      4.0, "impact_speed": 18.859343726824545, "collision_frames": 6, "offroad_frames":
      0, "brake_frames": 0, "start_ns": 1700000614000000000, "end_ns": 1700000617500000000},
      {"run": 37, "scenario_type": "stationary", "scene": "stationary-23", "seed":
      1718432187, "frames": 10, "collided": true, "collision_time_s": 5.0, "impact_speed":
      21.632810497477777, "collision_frames": 6, "offroad_frames": 0, "brake_frames":
      0, "start_ns": 1700000628000000000, "end_ns": 1700000632500000000}, {"run":
      38, "scenario_type": "stationary", "scene": "stationary-24", "seed": 2539511479,
      "frames": 9, "collided": true, "collision_time_s": 4.3, "impact_speed": 21.852464195550766,
      "collision_frames": 6, "offroad_frames": 0, "brake_frames": 0, "start_ns": 1700000643000000000,
      "end_ns": 1700000647000000000}, {"run": 39, "scenario_type": "frontal", "scene":
      "frontal-08", "seed": 1795469340, "frames": 13, "collided": true, "collision_time_s":
      6.3, "impact_speed": 17.33399223767552, "collision_frames": 6, "offroad_frames":
      0, "brake_frames": 0, "start_ns": 1700000657500000000, "end_ns": 1700000663500000000},
      {"run": 40, "scenario_type": "frontal", "scene": "frontal-09", "seed": 3061917981,
      "frames": 12, "collided": true, "collision_time_s": 5.6, "impact_speed": 16.588430288284048,
      "collision_frames": 7, "offroad_frames": 0, "brake_frames": 0, "start_ns": 1700000674000000000,
      "end_ns": 1700000679500000000}, {"run": 41, "scenario_type": "frontal", "scene":
      "frontal-10", "seed": 409516424, "frames": 13, "collided": true, "collision_time_s":
      6.5, "impact_speed": 14.350810332574083, "collision_frames": 6, "offroad_frames":
      0, "brake_frames": 0, "start_ns": 1700000690000000000, "end_ns": 1700000696000000000},
      {"run": 42, "scenario_type": "frontal", "scene": "frontal-11", "seed": 1234095979,
      "frames": 13, "collided": true, "collision_time_s": 6.3, "impact_speed": 16.39533154571556,
      "collision_frames": 6, "offroad_frames": 0, "brake_frames": 0, "start_ns": 1700000706500000000,
      "end_ns": 1700000712500000000}, {"run": 43, "scenario_type": "frontal", "scene":
      "frontal-12", "seed": 170637503, "frames": 11, "collided": true, "collision_time_s":
      5.5, "impact_speed": 17.30919334518828, "collision_frames": 6, "offroad_frames":
      0, "brake_frames": 0, "start_ns": 1700000723000000000, "end_ns": 1700000728000000000},
      {"run": 44, "scenario_type": "frontal", "scene": "frontal-13", "seed": 1768063000,
      "frames": 11, "collided": true, "collision_time_s": 5.3, "impact_speed": 14.341657937476514,
      "collision_frames": 6, "offroad_frames": 0, "brake_frames": 0, "start_ns": 1700000738500000000,
      "end_ns": 1700000743500000000}, {"run": 45, "scenario_type": "side", "scene":
      "side-08", "seed": 4242828111, "frames": 20, "collided": false, "collision_time_s":
      -1.0, "impact_speed": 0.0, "collision_frames": 0, "offroad_frames": 0, "brake_frames":
      0, "start_ns": 1700000754000000000, "end_ns": 1700000763500000000}, {"run":
      46, "scenario_type": "side", "scene": "side-09", "seed": 3662205100, "frames":
      11, "collided": true, "collision_time_s": 5.4, "impact_speed": 16.09018441291837,
      "collision_frames": 6, "offroad_frames": 0, "brake_frames": 0, "start_ns": 1700000774000000000,
      "end_ns": 1700000779000000000}, {"run": 47, "scenario_type": "side", "scene":
      "side-10", "seed": 1103501484, "frames": 13, "collided": true, "collision_time_s":
      6.5, "impact_speed": 15.632047048602525, "collision_frames": 6, "offroad_frames":
      0, "brake_frames": 0, "start_ns": 1700000789500000000, "end_ns": 1700000795500000000},
      {"run": 48, "scenario_type": "side", "scene": "side-11", "seed": 429721403,
      "frames": 11, "collided": true, "collision_time_s": 5.2, "impact_speed": 13.672569024428055,
      "collision_frames": 6, "offroad_frames": 0, "brake_frames": 0, "start_ns": 1700000806000000000,
      "end_ns": 1700000811000000000}, {"run": 49, "scenario_type": "side", "scene":
      "side-12", "seed": 1555315797, "frames": 11, "collided": true, "collision_time_s":
      5.4, "impact_speed": 16.752176814577407, "collision_frames": 6, "offroad_frames":
      0, "brake_frames": 0, "start_ns": 1700000821500000000, "end_ns": 1700000826500000000},
      {"run": 50, "scenario_type": "side", "scene": "side-13", "seed": 624087332,
      "frames": 11, "collided": true, "collision_time_s": 5.2, "impact_speed": 13.721044457866471,
      "collision_frames": 6, "offroad_frames": 0, "brake_frames": 0, "start_ns": 1700000837000000000,
      "end_ns": 1700000842000000000}, {"run": 51, "scenario_type": "nominal", "scene":
      "highway-3lane", "seed": 2535503458, "frames": 30, "collided": false, "collision_time_s":
      -1.0, "impact_speed": 0.0, "collision_frames": 0, "offroad_frames": 0, "brake_frames":
      0, "start_ns": 1700000852500000000, "end_ns": 1700000867000000000}, {"run":
      52, "scenario_type": "nominal", "scene": "merge", "seed": 3105692664, "frames":
      30, "collided": false, "collision_time_s": -1.0, "impact_speed": 0.0, "collision_frames":
      0, "offroad_frames": 0, "brake_frames": 0, "start_ns": 1700000877500000000,
      "end_ns": 1700000892000000000}, {"run": 53, "scenario_type": "nominal", "scene":
      "roundabout-north", "seed": 2461137601, "frames": 30, "collided": false, "collision_time_s":
      -1.0, "impact_speed": 0.0, "collision_frames": 0, "offroad_frames": 2, "brake_frames":
      0, "start_ns": 1700000902500000000, "end_ns": 1700000917000000000}, {"run":
      54, "scenario_type": "nominal", "scene": "intersection-left", "seed": 1071694966,
      "frames": 30, "collided": false, "collision_time_s": -1.0, "impact_speed": 0.0,
      "collision_frames": 0, "offroad_frames": 3, "brake_frames": 0, "start_ns": 1700000927500000000,
      "end_ns": 1700000942000000000}, {"run": 55, "scenario_type": "nominal", "scene":
      "two-way", "seed": 230693026, "frames": 30, "collided": false, "collision_time_s":
      -1.0, "impact_speed": 0.0, "collision_frames": 0, "offroad_frames": 0, "brake_frames":
      0, "start_ns": 1700000952500000000, "end_ns": 1700000967000000000}, {"run":
      56, "scenario_type": "nominal", "scene": "intersection-straight-busy", "seed":
      1220574594, "frames": 30, "collided": false, "collision_time_s": -1.0, "impact_speed":
      0.0, "collision_frames": 0, "offroad_frames": 0, "brake_frames": 0, "start_ns":
      1700000977500000000, "end_ns": 1700000992000000000}, {"run": 57, "scenario_type":
      "nominal", "scene": "intersection-right-quiet", "seed": 3813136342, "frames":
      30, "collided": false, "collision_time_s": -1.0, "impact_speed": 0.0, "collision_frames":
      0, "offroad_frames": 3, "brake_frames": 0, "start_ns": 1700001002500000000,
      "end_ns": 1700001017000000000}]'
    riskmonitor.split: train
    riskmonitor.set: all
    riskmonitor.seed: '0'
  ros_distro: jazzy
