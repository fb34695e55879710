"""The node's health bookkeeping, ROS-free: the planner's frame rate and its diagnostics."""
from diagnostic_msgs.msg import DiagnosticStatus
import pytest

from riskmonitor_ros.monitor_state import MonitorState
from riskmonitor_ros.status import aggregate_status, RateCheck


def _fed(rate_hz, seconds, start_s=0.0, window_s=5.0):
    state = MonitorState(2, start_s)
    n = int(rate_hz * seconds)
    for k in range(n):
        state.on_plan_message(start_s + k / rate_hz, window_s)
        state.on_scored(start_s + k / rate_hz, 1.0)
    return state, start_s + n / rate_hz


def test_frame_rate_counts_the_last_window_and_the_start_up_span():
    state, now = _fed(10.0, 8.0)
    assert state.frame_rate(now, 5.0) == pytest.approx(10.0, abs=0.25)
    early, now = _fed(20.0, 2.0)  # under a window since start: over the time since start
    assert early.frame_rate(now, 5.0) == pytest.approx(20.0, abs=0.5)
    assert state.frame_rate(now + 100.0, 5.0) == 0.0  # nothing in the window any more


@pytest.mark.parametrize('rate_hz,level', [(10.0, DiagnosticStatus.OK), (8.5, DiagnosticStatus.OK),
                                           (7.0, DiagnosticStatus.WARN),
                                           (13.0, DiagnosticStatus.WARN)])
def test_diagnostics_warn_outside_the_tolerance_as_frequency_status(rate_hz, level):
    state, now = _fed(rate_hz, 6.0)
    check = RateCheck(10.0, tolerance=0.2, window_s=5.0)
    status = aggregate_status('riskmonitor', 0, state, 1.0, now, rate=check).status[0]
    values = {kv.key: kv.value for kv in status.values}
    assert status.level == level, status.message
    assert float(values['frame_rate_hz']) == pytest.approx(rate_hz, abs=0.3)
    assert values['expected_rate_hz'] == '10'
    if level == DiagnosticStatus.WARN:
        assert status.message.startswith('planner frame rate')


def test_without_a_rate_check_nothing_is_reported_and_stale_wins_over_rate():
    state, now = _fed(10.0, 3.0)
    status = aggregate_status('riskmonitor', 0, state, 1.0, now).status[0]
    values = {kv.key for kv in status.values}
    assert 'frame_rate_hz' not in values
    stale = aggregate_status('riskmonitor', 0, state, 1.0, now + 5.0,
                             rate=RateCheck(10.0)).status[0]
    assert stale.level == DiagnosticStatus.STALE
