"""RiskMonitor in the closed loop over real ROS topics: the node in its own process brakes the
simulator, and decides exactly as the in-process RiskMonitorPolicy on the same runs."""
from fractions import Fraction
import time

from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
import pytest
from ros_harness import Client, diagnostic_values, next_domain_id
import torch

from riskmonitor_bench.evaluation.ros_loop import compare_decisions, run_ros_closed_loop
from riskmonitor_bench.sim import scenarios
from riskmonitor_bench.sim.episode import FrameContext, FrameOutput, run_episode
from riskmonitor_bench.resources import DEFAULT_CHECKPOINT, DEFAULT_PERCEPTION, DEFAULT_PLANNER
from riskmonitor_bench.sim.perception import perception_profile
from riskmonitor_bench.sim.planner import bf16_round, load_planner
from riskmonitor_bench.sim.policies import RiskMonitorPolicy
from riskmonitor_bench.sim.ros_brake import (FrameClock, node_process, RosBrakeSource,
                                             STATUS_TIMEOUT_S)
from riskmonitor_ros import tokens
from riskmonitor_ros.brake import brake_series, with_threshold
from riskmonitor_ros.frame_scorer import RiskScorer
from riskmonitor_ros.inference import resolve_precision
from riskmonitor_ros.thresholds import checkpoint_threshold

SCENE = 'stationary-00'  # an obstacle on a 2-lane road: the risk crosses the threshold, it brakes


def _inprocess(records):
    """Drive the ROS records' runs again with the in-process policy; return its records."""
    previous = torch.get_num_threads()
    torch.set_num_threads(1)  # as run_ros_closed_loop
    try:
        model = load_planner(DEFAULT_PLANNER)[0]  # the bundled checkpoint's world
        policy = RiskMonitorPolicy(DEFAULT_CHECKPOINT)
        perception = perception_profile(DEFAULT_PERCEPTION)
        out = []
        for r in records:
            run = run_episode(scenarios.scene(r['scene']), r['seed'], model, brake_source=policy,
                              perception_cfg=perception)
            out.append({'policy': 'riskmonitor', 'scene': r['scene'], 'seed': r['seed'],
                        'collided': run.collided, 'frames': len(run.braked),
                        'risks': list(policy.risks), 'brakes': list(policy.brakes)})
        return out
    finally:
        torch.set_num_threads(previous)


def test_ros_loop_brakes_as_the_in_process_policy():
    ros = run_ros_closed_loop('test', 'critical', 2, domain_id=next_domain_id(),
                              progress=False, scenes=[SCENE])
    assert [r['scene'] for r in ros] == [SCENE, SCENE]
    assert len({r['seed'] for r in ros}) == 2
    ref = _inprocess(ros)
    for a, b in zip(ros, ref):
        assert a['brakes'] == b['brakes']
        np.testing.assert_allclose(a['risks'], b['risks'], atol=1e-5)
        assert a['collided'] == b['collided'] and a['frames'] == b['frames']
        # each run is its own drive: stamps grow, with more than 1 s between runs
        assert np.all(np.diff(a['stamps_ns']) == 500_000_000)
    assert ros[1]['stamps_ns'][0] - ros[0]['stamps_ns'][-1] > 1_000_000_000
    assert any(b for r in ros for b in r['brakes'])  # the node braked the simulator
    cmp = compare_decisions(ros, ref)
    assert cmp['runs'] == 2 and cmp['frames'] == sum(r['frames'] for r in ros)
    assert cmp['brake_decisions_differ'] == 0 and cmp['runs_outcome_differs'] == 0
    assert cmp['max_risk_diff'] < 1e-5 and cmp['unmatched_runs'] == 0
    # and it finds a difference where there is one
    flipped = [dict(ref[0], brakes=[not b for b in ref[0]['brakes']]), ref[1]]
    cmp = compare_decisions(ros, flipped, details=True)
    assert cmp['brake_decisions_differ'] == ros[0]['frames']
    assert cmp['first_differences'] == [(SCENE, ros[0]['seed'], 0)]


def _frame(d, n_modes=6, n_agents=1):
    return FrameOutput(0.0, np.zeros(d, np.float32), np.zeros((n_agents, n_modes, d), np.float32),
                       np.zeros((6, 2)), np.zeros((n_agents, n_modes, 6, 2)),
                       np.ones((n_agents, n_modes)) / n_modes, np.zeros((n_agents, 5)))


def test_missing_node_is_a_clear_timeout_error():
    with RosBrakeSource(next_domain_id(), timeout_s=0.5) as source:
        start = time.monotonic()
        with pytest.raises(RuntimeError, match=r'no status .* within 0.5 s for frame 0 of run 0,'
                                               r' stamp 1700000000000000000 ns.*instead: nothing'):
            source(_frame(8), FrameContext(0, 0.0, 0.0, None))
        # it waited its own timeout_s, not the default STATUS_TIMEOUT_S (5 s)
        assert 0.5 <= time.monotonic() - start < STATUS_TIMEOUT_S
        assert source.brakes == []


def _expected_first_frame(frame):
    """Return (risk, brake) of a drive's first frame: the checkpoint's model and brake policy."""
    previous = torch.get_num_threads()
    try:
        scorer = RiskScorer(DEFAULT_CHECKPOINT, threads=1,  # the node's arithmetic (threads 1)
                            precision=resolve_precision('auto', 'cpu'))
        risk, _ = scorer.score(bf16_round(frame.plan_token), bf16_round(frame.motion_tokens))
    finally:
        torch.set_num_threads(previous)
    settings = with_threshold(checkpoint_threshold(scorer.record))  # the node's max_f1
    assert abs(risk - settings.threshold) > 0.05  # a clear decision, whatever the precision
    return risk, brake_series([risk], [0.0], settings)[0]


def _stale_after(statuses, stamp_ns=None):
    """Return how many stale faults a status recorder holds (after the status of stamp_ns)."""
    stamps = [tokens.stamp_to_ns(m.header.stamp) for _, m in statuses]
    start = 0 if stamp_ns is None else (stamps.index(stamp_ns) + 1 if stamp_ns in stamps
                                        else len(stamps))
    return sum(diagnostic_values(m).get('fault') == 'stale' for _, m in statuses[start:])


def test_stale_inside_a_run_and_invalid_tokens_are_errors():
    domain = next_domain_id()
    risk, brake = _expected_first_frame(_frame(256))
    with node_process(DEFAULT_CHECKPOINT, domain, timeout_s=0.3) as node, \
            RosBrakeSource(domain, node=node) as source:
        # A second subscriber sees the node's statuses as they come; the source's own queue
        # keeps them until it spins for a frame, and reads them before that frame's status.
        observer = Client(domain, 'status_observer')
        try:
            statuses = observer.record(DiagnosticArray, source.status_topic)
            source.wait_for_node()
            # stale since start-up (0.3 s without a frame): harmless before a run's first frame
            assert observer.spin_until(lambda: _stale_after(statuses) >= 2, 30)
            assert source(_frame(256), FrameContext(0, 0.0, 0.0, None)) == brake
            assert source.risks == [pytest.approx(risk, abs=1e-6)]  # ~/status: six decimals
            # a pause inside the run longer than the node's timeout_s: it went stale again
            first = source.stamps_ns[0]
            assert observer.spin_until(lambda: _stale_after(statuses, first) >= 2, 30)
            with pytest.raises(RuntimeError, match=r'fault status instead of the status of '
                                                   r'frame 1 of run 0.*stale'):
                source(_frame(256), FrameContext(1, 0.5, 0.0, None))
            with pytest.raises(RuntimeError, match=r'fault status .* frame 0 of run 1.*invalid'):
                source(_frame(8), FrameContext(0, 0.0, 0.0, None))  # d 8, the checkpoint's 256
            assert len(source.brakes) == 0  # the failed frames left no decision behind
        finally:
            observer.close()


def test_frame_clock_separates_runs_with_exact_stamps():
    clock = FrameClock()
    stamps = []
    for _ in range(3):
        clock.start_run()
        t = 0.0
        for _ in range(21):
            stamps.append(clock.stamp_ns(t))
            for _ in range(5):  # sim time adds up 0.1 s steps: 0.9999999999999999 s ...
                t += 0.1
    steps = np.diff(stamps)
    assert np.all(steps > 0) and np.sum(steps > 1_000_000_000) == 2  # three drives
    assert np.all(steps[steps < 1_000_000_000] == 500_000_000)
    # the node's brake clock, stamp_ns * 1e-9, is exact, as the in-process policy's times
    assert all(Fraction(s * 1e-9) == Fraction(s, 1_000_000_000) for s in stamps)
    with pytest.raises(ValueError, match='raise run_period_s'):
        clock.stamp_ns(59.0)
