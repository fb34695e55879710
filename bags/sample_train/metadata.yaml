rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  duration:
    nanoseconds: 602500000000
  starting_time:
    nanoseconds_since_epoch: 1700000000000000000
  message_count: 4102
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
    message_count: 586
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
    message_count: 586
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
    message_count: 586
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
    message_count: 586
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
    message_count: 586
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
    message_count: 586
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
    message_count: 586
  compression_format: ''
  compression_mode: ''
  relative_file_paths:
  - sample_train_0.mcap
  files:
  - path: sample_train_0.mcap
    starting_time:
      nanoseconds_since_epoch: 1700000000000000000
    duration:
      nanoseconds: 602500000000
    message_count: 4102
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
    riskmonitor.runs: '[{"run": 0, "scenario_type": "stationary", "scene": "stationary-2lane-20",
      "seed": 1085013212, "frames": 10, "collided": true, "collision_time_s": 4.6,
      "impact_speed": 13.523636345794376, "collision_frames": 6, "offroad_frames":
      0, "brake_frames": 0, "start_ns": 1700000000000000000, "end_ns": 1700000004500000000},
      {"run": 1, "scenario_type": "stationary", "scene": "stationary-3lane-obstacle-25",
      "seed": 3986029832, "frames": 10, "collided": true, "collision_time_s": 4.6,
      "impact_speed": 22.289102046901068, "collision_frames": 1, "offroad_frames":
      0, "brake_frames": 0, "start_ns": 1700000015000000000, "end_ns": 1700000019500000000},
      {"run": 2, "scenario_type": "stationary", "scene": "stationary-3lane-traffic-28",
      "seed": 1270160001, "frames": 10, "collided": true, "collision_time_s": 5.0,
      "impact_speed": 21.987000512916186, "collision_frames": 4, "offroad_frames":
      0, "brake_frames": 0, "start_ns": 1700000030000000000, "end_ns": 1700000034500000000},
      {"run": 3, "scenario_type": "frontal", "scene": "frontal-20-15", "seed": 352160367,
      "frames": 8, "collided": true, "collision_time_s": 3.9, "impact_speed": 31.183143221286656,
      "collision_frames": 6, "offroad_frames": 0, "brake_frames": 0, "start_ns": 1700000045000000000,
      "end_ns": 1700000048500000000}, {"run": 4, "scenario_type": "frontal", "scene":
      "frontal-25-20", "seed": 2505102203, "frames": 8, "collided": true, "collision_time_s":
      3.7, "impact_speed": 43.10478256015476, "collision_frames": 0, "offroad_frames":
      0, "brake_frames": 0, "start_ns": 1700000059000000000, "end_ns": 1700000062500000000},
      {"run": 5, "scenario_type": "frontal", "scene": "frontal-15-25", "seed": 1268521104,
      "frames": 8, "collided": true, "collision_time_s": 3.6, "impact_speed": 41.429905710051166,
      "collision_frames": 6, "offroad_frames": 0, "brake_frames": 0, "start_ns": 1700000073000000000,
      "end_ns": 1700000076500000000}, {"run": 6, "scenario_type": "side", "scene":
      "side-left-10-10", "seed": 207824712, "frames": 12, "collided": true, "collision_time_s":
      6.0, "impact_speed": 12.695847913788915, "collision_frames": 6, "offroad_frames":
      0, "brake_frames": 0, "start_ns": 1700000087000000000, "end_ns": 1700000092500000000},
      {"run": 7, "scenario_type": "side", "scene": "side-right-12-9", "seed": 3014538707,
      "frames": 13, "collided": true, "collision_time_s": 6.4, "impact_speed": 11.90427050960825,
      "collision_frames": 0, "offroad_frames": 0, "brake_frames": 0, "start_ns": 1700000103000000000,
      "end_ns": 1700000109000000000}, {"run": 8, "scenario_type": "side", "scene":
      "side-left-9-13", "seed": 113072221, "frames": 10, "collided": true, "collision_time_s":
      4.7, "impact_speed": 14.412926064233043, "collision_frames": 6, "offroad_frames":
      0, "brake_frames": 0, "start_ns": 1700000119500000000, "end_ns": 1700000124000000000},
      {"run": 9, "scenario_type": "nominal", "scene": "highway-3lane", "seed": 206606709,
      "frames": 30, "collided": false, "collision_time_s": -1.0, "impact_speed": 0.0,
      "collision_frames": 0, "offroad_frames": 0, "brake_frames": 0, "start_ns": 1700000134500000000,
      "end_ns": 1700000149000000000}, {"run": 10, "scenario_type": "nominal", "scene":
      "merge", "seed": 1590501032, "frames": 30, "collided": false, "collision_time_s":
      -1.0, "impact_speed": 0.0, "collision_frames": 0, "offroad_frames": 0, "brake_frames":
      0, "start_ns": 1700000159500000000, "end_ns": 1700000174000000000}, {"run":
      11, "scenario_type": "nominal", "scene": "roundabout-north", "seed": 2755400648,
      "frames": 30, "collided": false, "collision_time_s": -1.0, "impact_speed": 0.0,
      "collision_frames": 0, "offroad_frames": 4, "brake_frames": 0, "start_ns": 1700000184500000000,
      "end_ns": 1700000199000000000}, {"run": 12, "scenario_type": "nominal", "scene":
      "intersection-left", "seed": 559313020, "frames": 28, "collided": true, "collision_time_s":
      13.6, "impact_speed": 10.057046886247361, "collision_frames": 13, "offroad_frames":
      2, "brake_frames": 0, "start_ns": 1700000209500000000, "end_ns": 1700000223000000000},
      {"run": 13, "scenario_type": "nominal", "scene": "two-way", "seed": 9192602,
      "frames": 30, "collided": false, "collision_time_s": -1.0, "impact_speed": 0.0,
      "collision_frames": 0, "offroad_frames": 0, "brake_frames": 0, "start_ns": 1700000233500000000,
      "end_ns": 1700000248000000000}, {"run": 14, "scenario_type": "nominal", "scene":
      "intersection-straight-busy", "seed": 1738392871, "frames": 12, "collided":
      true, "collision_time_s": 6.0, "impact_speed": 9.031102313072516, "collision_frames":
      7, "offroad_frames": 0, "brake_frames": 0, "start_ns": 1700000258500000000,
      "end_ns": 1700000264000000000}, {"run": 15, "scenario_type": "nominal", "scene":
      "intersection-right-quiet", "seed": 2879356419, "frames": 30, "collided": false,
      "collision_time_s": -1.0, "impact_speed": 0.0, "collision_frames": 1, "offroad_frames":
      2, "brake_frames": 0, "start_ns": 1700000274500000000, "end_ns": 1700000289000000000},
      {"run": 16, "scenario_type": "stationary", "scene": "stationary-2lane-20", "seed":
      434272990, "frames": 9, "collided": true, "collision_time_s": 4.4, "impact_speed":
      15.509868166211652, "collision_frames": 6, "offroad_frames": 0, "brake_frames":
      0, "start_ns": 1700000299500000000, "end_ns": 1700000303500000000}, {"run":
      17, "scenario_type": "stationary", "scene": "stationary-3lane-obstacle-25",
      "seed": 488588382, "frames": 9, "collided": true, "collision_time_s": 4.2, "impact_speed":
      23.051092493242404, "collision_frames": 3, "offroad_frames": 0, "brake_frames":
      0, "start_ns": 1700000314000000000, "end_ns": 1700000318000000000}, {"run":
      18, "scenario_type": "stationary", "scene": "stationary-3lane-traffic-28", "seed":
      3684004624, "frames": 11, "collided": true, "collision_time_s": 5.1, "impact_speed":
      19.728632408205094, "collision_frames": 6, "offroad_frames": 0, "brake_frames":
      0, "start_ns": 1700000328500000000, "end_ns": 1700000333500000000}, {"run":
      19, "scenario_type": "frontal", "scene": "frontal-20-15", "seed": 2123211064,
      "frames": 9, "collided": true, "collision_time_s": 4.3, "impact_speed": 29.836849936528072,
      "collision_frames": 6, "offroad_frames": 0, "brake_frames": 0, "start_ns": 1700000344000000000,
      "end_ns": 1700000348000000000}, {"run": 20, "scenario_type": "frontal", "scene":
      "frontal-25-20", "seed": 3528487315, "frames": 8, "collided": true, "collision_time_s":
      3.9, "impact_speed": 41.52297088452768, "collision_frames": 6, "offroad_frames":
      0, "brake_frames": 0, "start_ns": 1700000358500000000, "end_ns": 1700000362000000000},
      {"run": 21, "scenario_type": "frontal", "scene": "frontal-15-25", "seed": 1353457224,
      "frames": 8, "collided": true, "collision_time_s": 3.8, "impact_speed": 38.07485259784055,
      "collision_frames": 6, "offroad_frames": 0, "brake_frames": 0, "start_ns": 1700000372500000000,
      "end_ns": 1700000376000000000}, {"run": 22, "scenario_type": "side", "scene":
      "side-left-10-10", "seed": 1883480489, "frames": 12, "collided": true, "collision_time_s":
      5.8, "impact_speed": 14.740373362208837, "collision_frames": 6, "offroad_frames":
      0, "brake_frames": 0, "start_ns": 1700000386500000000, "end_ns": 1700000392000000000},
      {"run": 23, "scenario_type": "side", "scene": "side-right-12-9", "seed": 3805202513,
      "frames": 20, "collided": false, "collision_time_s": -1.0, "impact_speed": 0.0,
      "collision_frames": 0, "offroad_frames": 0, "brake_frames": 0, "start_ns": 1700000402500000000,
      "end_ns": 1700000412000000000}, {"run": 24, "scenario_type": "side", "scene":
      "side-left-9-13", "seed": 2147139090, "frames": 11, "collided": true, "collision_time_s":
      5.2, "impact_speed": 14.561641123315592, "collision_frames": 6, "offroad_frames":
      0, "brake_frames": 0, "start_ns": 1700000422500000000, "end_ns": 1700000427500000000},
      {"run": 25, "scenario_type": "nominal", "scene": "highway-3lane", "seed": 2935756993,
      "frames": 30, "collided": false, "collision_time_s": -1.0, "impact_speed": 0.0,
      "collision_frames": 0, "offroad_frames": 0, "brake_frames": 0, "start_ns": 1700000438000000000,
      "end_ns": 1700000452500000000}, {"run": 26, "scenario_type": "nominal", "scene":
      "merge", "seed": 1382675420, "frames": 30, "collided": false, "collision_time_s":
      -1.0, "impact_speed": 0.0, "collision_frames": 0, "offroad_frames": 0, "brake_frames":
      0, "start_ns": 1700000463000000000, "end_ns": 1700000477500000000}, {"run":
      27, "scenario_type": "nominal", "scene": "roundabout-north", "seed": 894011314,
      "frames": 30, "collided": false, "collision_time_s": -1.0, "impact_speed": 0.0,
      "collision_frames": 0, "offroad_frames": 1, "brake_frames": 0, "start_ns": 1700000488000000000,
      "end_ns": 1700000502500000000}, {"run": 28, "scenario_type": "nominal", "scene":
      "intersection-left", "seed": 2784999125, "frames": 30, "collided": false, "collision_time_s":
      -1.0, "impact_speed": 0.0, "collision_frames": 2, "offroad_frames": 0, "brake_frames":
      0, "start_ns": 1700000513000000000, "end_ns": 1700000527500000000}, {"run":
      29, "scenario_type": "nominal", "scene": "two-way", "seed": 3242269374, "frames":
      30, "collided": false, "collision_time_s": -1.0, "impact_speed": 0.0, "collision_frames":
      0, "offroad_frames": 0, "brake_frames": 0, "start_ns": 1700000538000000000,
      "end_ns": 1700000552500000000}, {"run": 30, "scenario_type": "nominal", "scene":
      "intersection-straight-busy", "seed": 320517729, "frames": 30, "collided": false,
      "collision_time_s": -1.0, "impact_speed": 0.0, "collision_frames": 3, "offroad_frames":
      0, "brake_frames": 0, "start_ns": 1700000563000000000, "end_ns": 1700000577500000000},
      {"run": 31, "scenario_type": "nominal", "scene": "intersection-right-quiet",
      "seed": 543153329, "frames": 30, "collided": false, "collision_time_s": -1.0,
      "impact_speed": 0.0, "collision_frames": 2, "offroad_frames": 2, "brake_frames":
      0, "start_ns": 1700000588000000000, "end_ns": 1700000602500000000}]'
    riskmonitor.split: train
    riskmonitor.set: all
    riskmonitor.seed: '0'
  ros_distro: jazzy
