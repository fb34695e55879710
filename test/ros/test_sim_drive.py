"""`riskmonitor sim drive`: the benchmark world as a live planner beside the real node, over real
rclpy: every frame it publishes through the tap is scored, and the ego obeys the brake."""
import json
import subprocess
import sys

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import numpy as np
import pytest
from ros_harness import Client, diagnostic_values, next_domain_id, ros_env
from sensor_msgs.msg import Image

from riskmonitor_ros import tokens
from riskmonitor_bench.sim.drive import NODE, PLANNER_TOPICS, SCENE_GAP_S

pytestmark = pytest.mark.slow  # scenes driven in real time: `make test-all`


def _drive(domain, tmp_path, *extra):
    summary = tmp_path / 'drive.json'
    proc = subprocess.Popen(
        [sys.executable, '-m', 'riskmonitor_ros.cli.main', 'sim', 'drive', '--with-monitor',
         '--split', 'test', '--set', 'stationary', '--runs', '1', '--rate', '2',
         '--json', str(summary), *extra],
        env=ros_env(domain), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    return proc, summary


def test_every_frame_the_live_planner_publishes_is_scored_and_its_brake_obeyed(tmp_path):
    domain = next_domain_id()
    client = Client(domain)
    try:
        plans = client.record(Image, PLANNER_TOPICS['plan_token'])
        motions = client.record(Image, PLANNER_TOPICS['motion_tokens'])
        boxes = client.record(Image, PLANNER_TOPICS['agent_boxes'])
        statuses = client.record(DiagnosticArray, f'{NODE}/status')
        # Two scenes: in the default world's first one the stack sees the obstacle too late for
        # the monitor to brake before the impact; in the second it brakes in time to slow down.
        proc, summary_path = _drive(domain, tmp_path, '--runs', '2')
        client.spin_until(lambda: proc.poll() is not None, 180)
        output = proc.communicate(timeout=30)[0]
        assert proc.returncode == 0, output
        client.spin_for(0.5)
        summary = json.loads(summary_path.read_text())
        runs = summary['runs']
        assert len(runs) == 2
        assert summary['published'] == summary['frames'] == sum(r['frames'] for r in runs) \
            == len(plans) > 3
        stamps = [tokens.stamp_to_ns(m.header.stamp) for _, m in plans]
        assert stamps == sorted(stamps) and len(set(stamps)) == len(stamps)
        assert [tokens.stamp_to_ns(m.header.stamp) for _, m in motions] == stamps
        assert [tokens.stamp_to_ns(m.header.stamp) for _, m in boxes] == stamps
        for (_, plan), (_, motion) in zip(plans, motions):
            assert plan.height == 1 and plan.width == motion.width
            assert np.isfinite(tokens.image_to_array(motion)).all()
        frames = {tokens.stamp_to_ns(m.header.stamp): diagnostic_values(m) for _, m in statuses
                  if m.status[0].level in (DiagnosticStatus.OK, DiagnosticStatus.WARN)}
        assert sorted(frames) == stamps  # the monitor scored every frame, nothing else
        braked = [frames[s]['brake'] == 'true' for s in stamps]
        lasts = set(np.cumsum([r['frames'] for r in runs]) - 1)  # a brake there is too late
        assert any(b for i, b in enumerate(braked) if i not in lasts), \
            'a stationary obstacle ahead should make the monitor brake'
        # The ego obeyed: it braked on some control step, and never before the node's first
        # brake command (the frames before it drove free).
        first = braked.index(True)
        assert sum(r['brake_steps'] for r in runs) > 0
        assert sum(r['brake_frames'] for r in runs) <= len(stamps) - first
        # How late the loop ran is reported (the machine's, not a test's to judge).
        assert all(r['step_late_ms_max'] >= r['step_late_ms_p50'] >= 0.0 for r in runs)
    finally:
        client.close()


def test_without_its_brake_the_planner_ignores_the_monitor_and_drives_on(tmp_path):
    # Two scenes: their stamps grow and are apart by more than the node's sequence gap, so
    # its brake policy restarts at the second.
    domain = next_domain_id()
    client = Client(domain)
    try:
        plans = client.record(Image, PLANNER_TOPICS['plan_token'])
        proc, summary_path = _drive(domain, tmp_path, '--no-brake', '--runs', '2')
        client.spin_until(lambda: proc.poll() is not None, 180)
        output = proc.communicate(timeout=30)[0]
        assert proc.returncode == 0, output
        client.spin_for(0.5)
    finally:
        client.close()
    runs = json.loads(summary_path.read_text())['runs']
    assert [r['brake_steps'] for r in runs] == [0, 0] and all(r['frames'] > 0 for r in runs)
    stamps = np.array([tokens.stamp_to_ns(m.header.stamp) for _, m in plans])
    assert len(stamps) == sum(r['frames'] for r in runs) and (np.diff(stamps) > 0).all()
    gap_s = (stamps[runs[0]['frames']] - stamps[runs[0]['frames'] - 1]) * 1e-9
    assert gap_s >= SCENE_GAP_S > 1.0  # the node's sequence_gap_s is 1 s
