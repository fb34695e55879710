"""riskmonitor watch: the renderer on hand-made states, and the verb against a running node."""
import re
import signal
import subprocess
import sys
import time

import pytest
from ros_harness import (Client, controlled_checkpoint, motion_tokens, MOTION_TOPIC,
                         next_domain_id, PLAN_TOPIC, plan_token, publish_frame,
                         ros_env, stamp, start_node)
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import Image

from riskmonitor_ros.watch_view import render, sparkline, WatchState

HEALTH = {'frames': '70', 'unmatched': '2', 'duplicates': '0', 'late': '1', 'resets': '0',
          'rejected': '3', 'rejected_non_finite': '3', 'rejected_width': '0',
          'latency_p50_ms': '2.000', 'latency_p99_ms': '3.900', 'enabled': 'true'}


def _state():
    state = WatchState('/riskmonitor', started_s=0.0)
    for i in range(70):
        state.on_risk(i / 70, i * 0.1)
    state.on_brake(True, 6.0)
    state.on_status(1, 'brake', {'risk': '0.985714', 'member_0_risk': '0.970000',
                                 'member_1_risk': '0.990000', 'brake': 'true',
                                 'threshold': '0.527000', 'latency_ms': '2.125',
                                 'input_age_ms': '5.000'}, 6.9)
    state.on_diagnostics(2, 'invalid input messages', HEALTH, 6.5)
    return state


def test_render_shows_risk_history_brake_level_and_counters():
    text = '\n'.join(render(_state(), 7.0))
    assert 'risk      0.986   threshold 0.527' in text
    assert sparkline([i / 70 for i in range(10, 70)]) in text and 'last 60 frames' in text
    assert 'members   0.970 0.990' in text
    assert 'BRAKE' in text and 'for 1.0 s' in text
    assert '10.0 Hz' in text and 'frames 70' in text and '0.1 s ago' in text
    assert 'last 2.12 ms' in text and 'p50 2.00 ms' in text and 'p99 3.90 ms' in text
    assert 'ERROR  invalid input messages' in text
    assert 'rejected  3 (non_finite 3)' in text and 'unmatched 2' in text and 'late 1' in text
    assert '\x1b[' not in text
    coloured = '\n'.join(render(_state(), 7.0, colour=True))
    assert '\x1b[31mERROR\x1b[0m' in coloured and '\x1b[31m0.986\x1b[0m' in coloured


def test_render_shows_small_calibrated_risks_and_the_shift_warning():
    state = WatchState('/riskmonitor', started_s=0.0)
    state.on_risk(3.2e-5, 1.0)
    state.on_status(0, 'clear', {'risk': '3.2e-05', 'member_0_risk': '2e-05',
                                 'member_1_risk': '0.0125', 'brake': 'false',
                                 'threshold': '0.339', 'shift_score': '7.5',
                                 'shifted': 'true'}, 1.0)
    text = '\n'.join(render(state, 1.5))
    assert 'risk      3.2e-05   threshold 0.339' in text  # not 0.000
    assert 'members   2.0e-05 0.013' in text
    assert 'shift     7.50   tokens unlike the training frames' in text
    state.on_status(0, 'clear', {'risk': '0.2', 'shift_score': '0.9', 'shifted': 'false'}, 2.0)
    assert 'shift     0.90   like the training frames' in '\n'.join(render(state, 2.5))


def test_render_shows_the_horizons_and_the_warning():
    state = WatchState('/riskmonitor', started_s=0.0)
    state.on_risk(0.6, 1.0)
    state.on_status(0, 'clear', {'risk': '0.6', 'brake': 'false', 'threshold': '0.7',
                                 'warning': 'true', 'risk_within_1s': '0.05',
                                 'risk_within_2s': '0.3', 'risk_within_3s': '0.6'}, 1.0)
    text = '\n'.join(render(state, 1.5))
    assert 'within    1 s 0.050   2 s 0.300   3 s 0.600' in text
    assert 'warning    WARNING ' in text
    state.on_status(0, 'clear', {'risk': '0.1', 'warning': 'false'}, 2.0)
    text = '\n'.join(render(state, 2.5))
    assert 'warning   off' in text and 'within' not in text


def test_render_before_anything_arrived_and_after_a_fault():
    state = WatchState('/rm')
    text = '\n'.join(render(state, state.started_s + 3))
    assert 'no frame yet' in text and 'no /diagnostics yet' in text and 'never' in text
    state.on_risk(0.2, 1.0)
    state.on_brake(True, 5.0)
    state.on_status(3, 'no complete frame for 1.0 s', {'fault': 'stale', 'brake': 'true'}, 5.0)
    state.on_diagnostics(3, 'no complete frame for over 1.0 s', {'frames': '1'}, 5.0)
    text = '\n'.join(render(state, 6.0))
    assert 'fault: stale' in text and 'STALE' in text and '5.0 s ago' in text


def test_sparkline_and_rate():
    assert sparkline([0.0, 0.5, 1.0, 2.0, -1.0]) == '▁▅██▁'
    state = WatchState('/rm')
    for i in range(30):
        state.on_risk(0.1, 100.0 + i / 20)
    assert state.rate_hz(101.5) == pytest.approx(20.0)
    assert state.rate_hz(200.0) == 0.0


def _watch(domain, *extra):
    return subprocess.Popen([sys.executable, '-m', 'riskmonitor_ros.cli.main', 'watch', *extra],
                            env=ros_env(domain), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)


@pytest.fixture
def running_node(tmp_path):
    domain = next_domain_id()
    node = start_node(domain, controlled_checkpoint(tmp_path / 'ctl.safetensors'), tmp_path,
                      timeout_s=30.0)
    client = Client(domain)
    plan_pub = client.node.create_publisher(Image, PLAN_TOPIC, 10)
    motion_pub = client.node.create_publisher(Image, MOTION_TOPIC, 10)
    assert client.spin_until(lambda: plan_pub.get_subscription_count() > 0
                             and motion_pub.get_subscription_count() > 0, 30), node.log()
    yield domain, client, plan_pub, motion_pub
    client.close()
    assert node.stop() == 0, node.log()


def test_watch_shows_a_running_node_and_exits_after_its_duration(running_node):
    domain, client, plan_pub, motion_pub = running_node
    watch = _watch(domain, '--duration', '7')
    # The watch process imports and starts in 4 to 7 s, more on a loaded machine.
    assert client.spin_until(lambda: client.node.count_subscribers('/riskmonitor/risk') > 0,
                             60)
    # Frames at 10 Hz for 3 s: the watch sees them however late its subscriptions matched.
    for i in range(30):
        publish_frame(plan_pub, motion_pub, stamp(i), plan_token(True), motion_tokens(2, i))
        client.spin_for(0.1)
    out, err = watch.communicate(timeout=20)
    assert watch.returncode == 0, err
    last = out.strip().split('\n\n')[-1]  # a snapshot a second into the pipe, then the last
    assert 'risk      0.993   threshold 0.500' in last, out
    assert 'BRAKE' in last and 'health    OK' in last, last
    assert 0 < int(re.search(r'frames (\d+)', last).group(1)) <= 30, last  # the node's count
    assert re.search(r'rate      [1-9]\d*\.\d Hz', last) and 'rejected  0 (none)' in last, last


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_watch_exits_cleanly_on_a_signal(running_node, sig):
    domain, client, *_ = running_node
    watch = _watch(domain)
    # Its signal handlers are in place before its subscriptions appear.
    assert client.spin_until(lambda: client.node.count_subscribers('/diagnostics') > 0, 60)
    client.spin_for(1.5)  # a snapshot or two into the pipe first
    watch.send_signal(sig)
    out, err = watch.communicate(timeout=10)
    assert watch.returncode == 0, err
    assert 'riskmonitor watch  /riskmonitor' in out and 'Traceback' not in err


def _publish_until(client, plan_pub, motion_pub, done, timeout_s, first=0, period_s=0.1):
    """Publish risky frames every period_s from frame `first` until done() or timeout_s; return
    how many were published."""
    deadline = time.monotonic() + timeout_s
    i = first
    while not done() and time.monotonic() < deadline:
        publish_frame(plan_pub, motion_pub, stamp(i), plan_token(True), motion_tokens(2, i))
        i += 1
        client.spin_until(done, period_s)
    return i - first


def test_watch_once_prints_one_snapshot_of_a_scoring_node(running_node):
    domain, client, plan_pub, motion_pub = running_node
    statuses = client.record(DiagnosticArray, '/riskmonitor/status')
    scored = _publish_until(client, plan_pub, motion_pub, lambda: len(statuses) >= 10, 30)
    assert len(statuses) >= 10, f'{scored} frames published, {len(statuses)} scored'
    watch = _watch(domain, '--once', '--duration', '30')
    # The node keeps scoring, a frame a second (risk 0.993, over the threshold 0.5: it brakes),
    # while the watch starts, matches and takes its snapshot: the node's diagnostics come at
    # 1 Hz too, and the snapshot waits for a frame. --once ends it, not the duration.
    _publish_until(client, plan_pub, motion_pub, lambda: watch.poll() is not None, 40, scored,
                   period_s=1.0)
    out, err = watch.communicate(timeout=10)
    assert watch.returncode == 0, err
    snapshots = out.strip().split('\n\n')
    assert len(snapshots) == 1 and snapshots[0].startswith('riskmonitor watch  /riskmonitor'), out
    assert 'risk      0.993   threshold 0.500' in out and 'members   0.993 0.993' in out, out
    assert re.search(r'brake      BRAKE  for \d+\.\d s', out), out
    assert 'health    OK  ok' in out and 'rejected  0 (none)' in out, out
    assert int(re.search(r'frames (\d+)', out).group(1)) >= 10, out  # the node's count
    assert '\x1b[' not in out and err == '', err  # a pipe: no colours; nothing went wrong


def test_watch_once_without_a_node_exits_1_with_one_line():
    domain = next_domain_id()  # nothing runs there
    started = time.monotonic()
    watch = _watch(domain, '--once', '--duration', '2')
    out, err = watch.communicate(timeout=60)
    assert watch.returncode == 1 and out == '', out
    assert err.strip().splitlines() == [
        'riskmonitor watch: error: no /diagnostics from /riskmonitor within 2 s (is it running, '
        'on this ROS_DOMAIN_ID?)'], err
    assert time.monotonic() - started >= 2.0  # it waited its --duration for the node
