# Runtime behaviour of riskmonitor_node. The architecture, d, N_m and the default threshold
# live in the checkpoint; set `threshold` here only to override the checkpoint's.
riskmonitor:
  ros__parameters:
    checkpoint: ''            # .safetensors, or .onnx with backend onnxruntime; empty: the bundled one
    backend: torch            # torch | onnxruntime (the onnx extra)
    device: cpu               # cpu or cuda (torch)
    precision: auto           # fp32 | bf16 (torch) | int8 (onnxruntime) | auto (fastest, timed at start-up)
    threads: 1                # CPU threads: 1 is fastest for N_a ~50, 2 for N_a ~300
    brake_horizon_s: 0.0      # > 0: brake on that time-to-collision horizon's risk (graded)
    hysteresis: 0.2           # release under threshold * (1 - hysteresis)
    engage_frames: 1          # consecutive frames over threshold before braking
    min_hold_s: 1.0           # shortest brake, seconds of frame stamps
    sequence_gap_s: 1.0       # a longer stamp gap (or a stamp going back) restarts the brake policy
    timeout_s: 1.0            # no complete frame for this long = stale inputs (steady clock)
    on_stale: brake           # brake | hold | release
    on_invalid: brake         # brake | ignore
    stale_rate_hz: 10.0       # repeat brake and status this often while stale
    slop_s: 0.0               # 0 = pair plan and motion tokens by exact stamp
    unmatched_expiry_s: 1.0   # drop and count half frames after this long
    max_agents: 1000          # refuse motion tokens of more agents
    qos_reliability: reliable # reliable | best_effort
    qos_depth: 10
    brake_qos_durability: transient_local  # ~/brake, ~/warning: a late subscriber gets the current command
    brake_qos_reliability: reliable
    brake_qos_depth: 1
    expected_rate_hz: 0.0     # the planner's frame rate; > 0: /diagnostics WARNs outside rate_tolerance
    rate_tolerance: 0.1
    rate_window_s: 5.0
    geometry_inputs: auto     # fused checkpoints: auto (tokens alone where geometry is missing) | required | off
    geometry_wait_s: 0.1      # a token frame waits this long for the planner's geometry
