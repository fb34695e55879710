"""diagnostic_msgs messages of the node: per-frame status, fault status, aggregated health."""
from dataclasses import dataclass

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from riskmonitor_ros import tokens


@dataclass(frozen=True)
class RateCheck:
    """The planner's expected frame rate: within expected_hz * (1 -/+ tolerance) is OK."""

    expected_hz: float
    tolerance: float = 0.1  # diagnostic_updater's FrequencyStatusParam default
    window_s: float = 5.0  # its window of 5 updates at 1 Hz

    def holds(self, measured_hz):
        return (self.expected_hz * (1 - self.tolerance) <= measured_hz
                <= self.expected_hz * (1 + self.tolerance))


def _array(stamp_ns, status):
    msg = DiagnosticArray()
    msg.header.stamp.sec, msg.header.stamp.nanosec = tokens.ns_to_stamp(max(0, stamp_ns))
    msg.status = [status]
    return msg


def _status(name, level, message, values):
    return DiagnosticStatus(level=level, name=name, message=message, hardware_id=name,
                            values=[KeyValue(key=k, value=str(v)) for k, v in values])


def frame_status(node_name, stamp_ns, risk, members, brake, threshold, latency_ms, age_ms,
                 shift_score=None, shifted=False, warning=None, horizons=(), inputs=None,
                 token_risk=None):
    """Return the ~/status message of one scored frame (stamped with the frame's stamp).

    horizons: (seconds, risk) pairs of the time-to-collision horizons; inputs: what scored the
    frame when the checkpoint has a fused monitor ('tokens+geometry' or 'tokens'), with
    token_risk, the tokens' own risk.
    """
    # Nine significant digits hold a float32 exactly: a calibrated risk on nominal traffic is
    # often under 1e-4, where six decimals would keep one digit.
    values = [('risk', f'{risk:.9g}')]
    values += [(f'member_{i}_risk', f'{r:.9g}') for i, r in enumerate(members)]
    values += [('brake', str(bool(brake)).lower()), ('threshold', f'{threshold:.6f}'),
               ('latency_ms', f'{latency_ms:.3f}'), ('input_age_ms', f'{age_ms:.3f}')]
    if warning is not None:
        values.append(('warning', str(bool(warning)).lower()))
    values += [(f'risk_within_{h:g}s', f'{r:.9g}') for h, r in horizons]
    if shift_score is not None:
        values += [('shift_score', f'{shift_score:.4f}'), ('shifted', str(bool(shifted)).lower())]
    if inputs is not None:
        values += [('inputs', inputs), ('token_risk', f'{token_risk:.9g}')]
    level = DiagnosticStatus.WARN if brake else DiagnosticStatus.OK
    return _array(stamp_ns, _status(f'{node_name}: frame', level,
                                    'brake' if brake else 'clear', values))


def fault_status(node_name, stamp_ns, fault, message, brake, threshold):
    """Return the ~/status message sent while inputs are stale or invalid (no risk value)."""
    level = DiagnosticStatus.STALE if fault == 'stale' else DiagnosticStatus.ERROR
    values = [('fault', fault), ('brake', str(bool(brake)).lower()),
              ('threshold', f'{threshold:.6f}')]
    return _array(stamp_ns, _status(f'{node_name}: frame', level, message, values))


def aggregate_status(node_name, stamp_ns, state, timeout_s, now_s, invalid_window_s=1.0,
                     rate=None):
    """Return the 1 Hz /diagnostics message with the monitor's level and counters.

    rate: a RateCheck, or None: the planner's frame rate is reported and, outside its
    tolerance, WARN (unless a worse level holds), as diagnostic_updater's FrequencyStatus.
    """
    measured = None if rate is None else state.frame_rate(now_s, rate.window_s)
    if not state.enabled:
        level, message = DiagnosticStatus.WARN, state.disabled_reason
    elif state.is_stale(now_s, timeout_s):
        level, message = DiagnosticStatus.STALE, f'no complete frame for over {timeout_s} s'
    elif state.invalid_recently(now_s, invalid_window_s):
        level, message = DiagnosticStatus.ERROR, 'invalid input messages'
    elif state.shifted_recently(now_s, invalid_window_s):
        level, message = DiagnosticStatus.WARN, 'input shift: tokens unlike the training frames'
    elif rate is not None and not rate.holds(measured):
        level = DiagnosticStatus.WARN
        message = (f'planner frame rate {measured:.1f} Hz, expected {rate.expected_hz:g} Hz '
                   f'+/- {100 * rate.tolerance:g} %')
    else:
        level, message = DiagnosticStatus.OK, 'ok'
    p50, p99 = state.latency_percentiles()
    counters = state.expired
    values = [('frames', state.frames), ('unmatched', counters.expired),
              ('duplicates', counters.duplicates), ('late', counters.late),
              ('resets', counters.resets),
              ('rejected', sum(state.rejected.values())), ('shifted', state.shifted)]
    values += [(f'rejected_{reason}', state.rejected[reason]) for reason in tokens.REASONS]
    values += [('latency_p50_ms', f'{p50:.3f}'), ('latency_p99_ms', f'{p99:.3f}'),
               ('enabled', str(state.enabled).lower())]
    if rate is not None:
        values += [('frame_rate_hz', f'{measured:.3f}'),
                   ('expected_rate_hz', f'{rate.expected_hz:g}')]
    return _array(stamp_ns, _status(f'{node_name}: monitor', level, message, values))
