"""The node's ROS parameters: declared once, with descriptions and ranges, in one place."""
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

from riskmonitor_ros import thresholds
from riskmonitor_ros.brake import BrakeSettings
from riskmonitor_ros.fusion import GEOMETRY_INPUTS
from riskmonitor_ros.resources import DEFAULT_CHECKPOINT

FAULT_ACTIONS = {
    'on_stale': ('brake', 'hold', 'release'),
    'on_invalid': ('brake', 'ignore'),
}
QOS_CHOICES = {
    'qos_reliability': ('reliable', 'best_effort'),
    'brake_qos_reliability': ('reliable', 'best_effort'),
    'brake_qos_durability': ('transient_local', 'volatile'),
}
# Parameters that may change while the node runs; the others are read-only.
RUNTIME = ('threshold', 'warning_threshold', 'hysteresis', 'engage_frames', 'min_hold_s',
           'sequence_gap_s', 'timeout_s', 'on_stale', 'on_invalid')
BRAKE_FIELDS = ('hysteresis', 'engage_frames', 'min_hold_s', 'sequence_gap_s')


def _float(description, low, high, read_only=False):
    return ParameterDescriptor(description=description, read_only=read_only,
                               floating_point_range=[FloatingPointRange(
                                   from_value=float(low), to_value=float(high))])


def _int(description, low, high, read_only=False):
    return ParameterDescriptor(description=description, read_only=read_only,
                               integer_range=[IntegerRange(from_value=low, to_value=high)])


def _text(description, read_only=False):
    return ParameterDescriptor(description=description, read_only=read_only)


class NodeParams:
    """Current parameter values as attributes."""

    def update(self, values):
        """Apply accepted parameter changes."""
        self.__dict__.update(values)

    def runtime_values(self):
        """Return the values of the runtime-changeable parameters."""
        return {name: getattr(self, name) for name in RUNTIME}

    def brake_settings(self, values=None):
        """Return the brake policy's settings (of `values`, default the current ones)."""
        values = values or self.__dict__
        return BrakeSettings(threshold=values['threshold'],
                             **{k: values[k] for k in BRAKE_FIELDS})

    def warning_settings(self, values=None):
        """Return the warning's settings: the brake policy's, at warning_threshold."""
        values = values or self.__dict__
        return BrakeSettings(threshold=values['warning_threshold'],
                             **{k: values[k] for k in BRAKE_FIELDS})


def declare_parameters(node, load_scorer):
    """Declare every parameter on `node`; load the checkpoint first (it sets the threshold)."""
    p = NodeParams()

    def declare(name, default, descriptor):
        # A managed node configured again (after cleanup) keeps the values it has.
        value = (node.get_parameter(name) if node.has_parameter(name)
                 else node.declare_parameter(name, default, descriptor)).value
        setattr(p, name, value)

    declare('checkpoint', '', _text('RiskMonitor checkpoint (.safetensors) or its ONNX export '
                                    '(.onnx, backend onnxruntime); empty: the one bundled with '
                                    'the package', True))
    declare('backend', 'torch', _text(
        'torch or onnxruntime (the onnx extra; a .safetensors checkpoint is exported in memory '
        'at start-up, a .onnx file is read as it is)', True))  # RiskScorer refuses other values
    declare('device', 'cpu', _text('torch device: cpu or cuda', True))
    declare('threads', 0, _int('CPU threads of the backend, 0 = its default (torch: all '
                               'cores, onnxruntime: one)', 0, 64, True))
    declare('precision', 'auto', _text(
        'fp32; bf16 (torch) or int8 (onnxruntime); auto: the fastest of the backend\'s, timed '
        'at start-up (a lower one only when 10 % faster than fp32). docs/performance.md has '
        'the accuracy cost of each on the test bags', True))
    scorer = load_scorer(p.checkpoint or str(DEFAULT_CHECKPOINT), p.device, p.threads,
                         p.precision, p.backend)
    declare('threshold_mode', 'max_f1', _text(
        "how the default threshold comes from the checkpoint's validation frames: max_f1, "
        'false_alarm (at most false_alarm_budget of safe frames alarmed) or miss (conformal: '
        'at most miss_budget of collision frames missed)', True))
    declare('false_alarm_budget', thresholds.DEFAULT_FALSE_ALARM_BUDGET,
            _float('false_alarm mode: largest share of safe validation frames over the threshold',
                   0.0, 0.999, True))
    declare('miss_budget', thresholds.DEFAULT_MISS_BUDGET,
            _float('miss mode: the bound on the expected share of collision frames missed',
                   0.001, 0.999, True))
    declare('threshold', thresholds.checkpoint_threshold(
                scorer.record, p.threshold_mode, p.false_alarm_budget, p.miss_budget),
            _float('brake when the calibrated risk is at or over this (default: from '
                   'threshold_mode)', 0.0, 1.0))
    # The brake defaults are BrakeSettings', which riskmonitor score uses too.
    declare('warning_threshold', p.threshold, _float(
        '~/warning engages at this risk of a collision along the whole plan (3 s), through the '
        'brake policy; default: the brake threshold', 0.0, 1.0))
    declare('brake_horizon_s', 0.0, _float(
        'graded braking: ~/brake on the risk of a collision within this horizon (one of the '
        "checkpoint's time-to-collision horizons, e.g. 1.0) instead of along the whole plan; "
        '0 = the whole plan', 0.0, 60.0, True))
    declare('hysteresis', BrakeSettings.hysteresis,
            _float('release under threshold * (1 - hysteresis)', 0.0, 0.999))
    declare('engage_frames', BrakeSettings.engage_frames,
            _int('consecutive frames over threshold before braking', 1, 1000))
    declare('min_hold_s', BrakeSettings.min_hold_s,
            _float('shortest brake, seconds of frame stamps', 0.0, 60.0))
    declare('sequence_gap_s', BrakeSettings.sequence_gap_s,
            _float('a stamp gap longer than this (or a stamp going back) restarts the brake '
                   'policy, seconds; riskmonitor score --sequence-gap-s', 0.001, 3600.0))
    declare('timeout_s', 1.0, _float('inputs are stale without a complete frame for this long, '
                                     'seconds (steady clock)', 0.01, 60.0))
    declare('on_stale', 'brake', _text('while inputs are stale: brake, hold (keep the last '
                                       'command) or release'))
    declare('on_invalid', 'brake', _text('on a message that breaks the token contract: brake '
                                         '(until the next valid frame) or ignore (count only)'))
    declare('stale_rate_hz', 10.0, _float('rate of the repeated brake and status while stale',
                                          0.1, 1000.0, True))
    declare('slop_s', 0.0, _float('pair plan and motion messages whose stamps differ by at most '
                                  'this, seconds (0 = exact match)', 0.0, 1.0, True))
    declare('unmatched_expiry_s', 1.0, _float('drop (and count) a half frame after waiting '
                                              'this long, seconds', 0.01, 60.0, True))
    declare('max_agents', 1000, _int('refuse motion tokens of more agents than this', 0, 100000,
                                     True))
    declare('qos_reliability', 'reliable', _text('reliable or best_effort (inputs and outputs)',
                                                 True))
    declare('qos_depth', 10, _int('QoS history depth', 1, 1000, True))
    # The safety topics as Autoware's vehicle_cmd_gate publishes its emergency command: a
    # controller that subscribes late (transient_local) still gets the current command.
    declare('brake_qos_durability', 'transient_local', _text(
        '~/brake and ~/warning: transient_local (a subscriber that joins late, with '
        'transient_local, receives the current command) or volatile', True))
    declare('brake_qos_reliability', 'reliable', _text(
        '~/brake and ~/warning: reliable or best_effort', True))
    declare('brake_qos_depth', 1, _int('~/brake and ~/warning: history depth (keep last)', 1,
                                       1000, True))
    declare('expected_rate_hz', 0.0, _float(
        "the planner's frame rate (plan-token messages per second): /diagnostics reports the "
        'measured rate and WARNs outside rate_tolerance of it; 0 = not checked', 0.0, 10000.0,
        True))
    declare('rate_tolerance', 0.1, _float(
        'allowed relative deviation from expected_rate_hz (diagnostic_updater\'s default)',
        0.0, 10.0, True))
    declare('rate_window_s', 5.0, _float('window of the measured frame rate, seconds', 0.1,
                                         600.0, True))
    fusion = scorer.record.fusion
    declare('geometry_inputs', 'auto', _text(
        "the planner's plan_waypoints, agent_trajectories, mode_scores and agent_boxes topics, "
        'for a checkpoint with a fused monitor (riskmonitor train --fuse-geometry): auto (fuse '
        'where a frame has them, the tokens alone where it has not, said in ~/status), '
        'required (refuse a frame without them, as an invalid input) or off (tokens only)',
        True))
    declare('geometry_wait_s', 0.1, _float(
        "how long a token frame waits for the planner's geometry of its stamp, seconds (only "
        'while the geometry topics have publishers)', 0.0, 10.0, True))
    declare('fused_threshold', fusion.threshold if fusion else 0.5, _float(
        'brake threshold on the fused risk (default: max F1 on the validation frames, fitted '
        'with the fusion); frames scored by the tokens alone use threshold', 0.0, 1.0, True))
    if p.geometry_inputs not in GEOMETRY_INPUTS:
        raise ValueError(f'parameter geometry_inputs must be one of {GEOMETRY_INPUTS}, got '
                         f'{p.geometry_inputs!r}')
    if p.geometry_inputs == 'required' and fusion is None:
        raise ValueError('parameter geometry_inputs = required: the checkpoint has no fused '
                         'monitor (train it with riskmonitor train --fuse-geometry)')
    for name, allowed in FAULT_ACTIONS.items():
        if getattr(p, name) not in allowed:
            raise ValueError(f'parameter {name} must be one of {allowed}, got '
                             f'{getattr(p, name)!r}')
    for name, allowed in QOS_CHOICES.items():
        if getattr(p, name) not in allowed:
            raise ValueError(f'parameter {name} must be one of {allowed}, got '
                             f'{getattr(p, name)!r}')
    p.brake_settings()  # raises ValueError on an inconsistent combination
    p.warning_settings()
    horizons = scorer.horizons_s
    if p.brake_horizon_s and not any(abs(h - p.brake_horizon_s) < 1e-9 for h in horizons):
        raise ValueError(f'parameter brake_horizon_s = {p.brake_horizon_s}: the checkpoint has '
                         + (f'horizons {", ".join(f"{h:g}" for h in horizons)} s'
                            if horizons else 'no time-to-collision horizons'))
    return p
