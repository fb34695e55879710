"""riskmonitor_node over real rclpy and Fast DDS: the node, the test client and publishers in
separate processes, each test on its own ROS domain."""
from importlib.metadata import entry_points
import os
from pathlib import Path
import runpy
import subprocess
import sys
import time
import types

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import numpy as np
import pytest
from rcl_interfaces.msg import Parameter as ParameterMsg
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from ros_harness import (Client, controlled_checkpoint, D, diagnostic_values, motion_tokens,
                         MOTION_TOPIC, N_MODES, next_domain_id, PLAN_TOPIC, plan_token,
                         publish_frame, riskmonitor_checkpoint, ros_env, stamp, start_node)
from sensor_msgs.msg import Image
from std_msgs.msg import Bool, Float32
from std_srvs.srv import SetBool
import yaml

from riskmonitor_ros import tokens
from riskmonitor_ros.brake import brake_series, BrakeSettings
from riskmonitor_ros.checkpoint import load_checkpoint, read_checkpoint_info, save_checkpoint
from riskmonitor_ros.frame_scorer import RiskScorer

NODE = '/riskmonitor'


class Rig:
    """One node process plus a client recording its outputs."""

    def __init__(self, tmp_path, checkpoint, **params):
        self.domain = next_domain_id()
        self.node = start_node(self.domain, checkpoint, tmp_path, **params)
        self.client = Client(self.domain)
        self.risk = self.client.record(Float32, f'{NODE}/risk')
        self.brake = self.client.record(Bool, f'{NODE}/brake')
        self.status = self.client.record(DiagnosticArray, f'{NODE}/status')
        self.diag = self.client.record(DiagnosticArray, '/diagnostics')
        self.plan_pub = self.client.node.create_publisher(Image, PLAN_TOPIC, 10)
        self.motion_pub = self.client.node.create_publisher(Image, MOTION_TOPIC, 10)

    def wait_ready(self, timeout_s=30):
        ready = self.client.spin_until(
            lambda: (self.plan_pub.get_subscription_count() > 0
                     and self.motion_pub.get_subscription_count() > 0
                     and self.client.node.count_publishers(f'{NODE}/brake') > 0
                     and len(self.diag) > 0), timeout_s)
        assert ready, self.node.log()

    def frame(self, i, plan, motion):
        publish_frame(self.plan_pub, self.motion_pub, stamp(i), plan, motion)

    def wait_frames(self, n, timeout_s=10):
        """Wait until n frames' risk, brake and status messages have all arrived."""
        assert self.client.spin_until(
            lambda: len(self.risk) >= n and len(self.frame_statuses()) >= n
            and len(self.brake) >= n, timeout_s), self.node.log()

    def frame_statuses(self):
        return [m for _, m in self.status if m.status[0].level in (DiagnosticStatus.OK,
                                                                   DiagnosticStatus.WARN)]

    def last_diag(self):
        return self.diag[-1][1].status[0]

    def close(self):
        self.client.close()
        return self.node.stop()


@pytest.fixture
def rig_factory(tmp_path):
    rigs = []

    def make(checkpoint=None, **params):
        ckpt = checkpoint or controlled_checkpoint(tmp_path / f'ctl{len(rigs)}.safetensors')
        rig = Rig(tmp_path, ckpt, **params)
        rigs.append(rig)
        rig.wait_ready()
        return rig
    yield make
    for rig in rigs:
        assert rig.close() == 0, rig.node.log()


@pytest.mark.parametrize('backend,precision,model_file', [
    ('torch', 'fp32', 'safetensors'), ('torch', 'bf16', 'safetensors'),
    # int8 from the fp32 export, quantized by the node at load; a checkpoint exported at load
    # under onnxruntime is score's test_onnxruntime_backend_scores_as_torch (exported_now).
    ('onnxruntime', 'fp32', 'onnx'), ('onnxruntime', 'int8', 'onnx')])
def test_scores_paired_frames_like_the_offline_scorer(rig_factory, tmp_path, backend, precision,
                                                      model_file):
    ckpt = riskmonitor_checkpoint(tmp_path / 'rm.safetensors')
    if model_file == 'onnx':  # the export a C++ stack would load, read by the node as it is
        from riskmonitor_ros import onnx_model
        onnx_model.export(ckpt, tmp_path / 'rm.onnx')
        ckpt = tmp_path / 'rm.onnx'
    rig = rig_factory(ckpt, timeout_s=30.0, precision=precision, backend=backend)
    agents = [3, 0, 1, 5]
    frames = [(np.random.default_rng(i).normal(size=(1, D)).astype(np.float32),
               motion_tokens(n, seed=i)) for i, n in enumerate(agents)]
    for i, (plan, motion) in enumerate(frames):
        rig.frame(i, plan, motion)
    assert rig.client.spin_until(lambda: len(rig.frame_statuses()) == len(frames), 10), \
        rig.node.log()
    scorer = RiskScorer(ckpt, precision=precision, backend=backend)
    expected = [scorer.score(p[0], m) for p, m in frames]
    assert [m.data for _, m in rig.risk] == pytest.approx([r for r, _ in expected], abs=1e-6)
    assert f'{backend} {precision}' in rig.node.log()
    statuses = rig.frame_statuses()
    assert len(statuses) == len(frames)
    for i, (msg, (_, members)) in enumerate(zip(statuses, expected)):
        assert tokens.stamp_to_ns(msg.header.stamp) == stamp(i)
        values = diagnostic_values(msg)
        assert [float(values[f'member_{k}_risk']) for k in range(3)] == pytest.approx(
            members, abs=1e-5)
        assert float(values['latency_ms']) > 0 and 'input_age_ms' in values
        assert values['threshold'] == '0.500000'
    assert len([b for _, b in rig.brake]) == len(frames)


def _node_and_offline_brakes(rig, pattern, settings):
    """Publish frames 0.1 s apart, risky or not by pattern; return (node's, offline) brakes."""
    for i, risky in enumerate(pattern):
        rig.frame(i, plan_token(risky), motion_tokens(1))
    rig.wait_frames(len(pattern))
    brakes = [diagnostic_values(m)['brake'] == 'true' for m in rig.frame_statuses()]
    risks = [m.data for _, m in rig.risk]
    return brakes, brake_series(risks, [i * 0.1 for i in range(len(pattern))], settings)


def test_brake_engages_and_releases_as_the_policy_says(rig_factory):
    rig = rig_factory(engage_frames=2, min_hold_s=0.0, hysteresis=0.2, timeout_s=30.0)
    pattern = [0, 1, 0, 1, 1, 1, 0, 0, 1, 0]
    for i, risky in enumerate(pattern):
        rig.frame(i, plan_token(risky), motion_tokens(2))
        rig.client.spin_for(0.03)
    assert rig.client.spin_until(lambda: len(rig.frame_statuses()) == len(pattern), 10), \
        rig.node.log()
    risks = [m.data for _, m in rig.risk]
    expected = brake_series(risks, range(len(risks)),
                            BrakeSettings(0.5, 0.2, engage_frames=2, min_hold_s=0.0))
    frame_brakes = [diagnostic_values(m)['brake'] == 'true' for m in rig.frame_statuses()]
    assert frame_brakes == expected
    assert expected == [False, False, False, False, True, True, False, False, False, False]


def test_brake_hold_runs_on_frame_stamps_like_offline_scoring(rig_factory):
    rig = rig_factory(min_hold_s=0.5, hysteresis=0.0, timeout_s=30.0)
    pattern = [1, 0, 0, 0, 0, 0, 0, 0]  # frames 0.1 s apart, published as fast as possible
    brakes, offline = _node_and_offline_brakes(
        rig, pattern, BrakeSettings(0.5, 0.0, engage_frames=1, min_hold_s=0.5))
    assert brakes == offline == [True] * 5 + [False] * 3  # held for 0.5 s of stamp time


def test_pairing_with_shuffled_duplicated_and_missing_halves(rig_factory):
    rig = rig_factory(unmatched_expiry_s=0.3, timeout_s=30.0)
    plan, motion = plan_token(False), motion_tokens(1)
    tk = tokens.array_to_image
    rig.motion_pub.publish(tk(motion, stamp(0)))   # motion first
    rig.plan_pub.publish(tk(plan, stamp(0)))
    rig.plan_pub.publish(tk(plan, stamp(1)))       # frame 1 never gets its motion tokens
    rig.plan_pub.publish(tk(plan, stamp(2)))
    rig.motion_pub.publish(tk(motion, stamp(2)))
    rig.motion_pub.publish(tk(motion, stamp(2)))   # duplicate of a scored frame
    rig.motion_pub.publish(tk(motion, stamp(3)))   # plan tokens of frame 3 never come
    assert rig.client.spin_until(lambda: len(rig.risk) == 2, 10), rig.node.log()
    rig.client.spin_for(1.5)  # frame 3's half expires; diagnostics publish at 1 Hz
    assert len(rig.risk) == 2
    assert [tokens.stamp_to_ns(m.header.stamp) for m in rig.frame_statuses()] == [stamp(0),
                                                                                  stamp(2)]
    values = diagnostic_values(rig.diag[-1][1])
    assert values['frames'] == '2'
    assert int(values['unmatched']) == 2 and int(values['duplicates']) == 1


def _bad_images():
    good = tokens.array_to_image(motion_tokens(2), stamp(1))
    cases = {}
    msg = tokens.array_to_image(plan_token(False), stamp(1))
    msg.encoding = 'rgb8'
    cases['encoding'] = ('plan', msg)
    msg = tokens.array_to_image(plan_token(False), stamp(1))
    data = np.frombuffer(bytes(msg.data), '<f4').copy()
    data[3] = np.nan
    msg.data = data.tobytes()
    cases['non_finite'] = ('plan', msg)
    cases['width'] = ('plan', tokens.array_to_image(np.zeros((1, D + 1)), stamp(1)))
    cases['shape'] = ('motion', tokens.array_to_image(np.zeros((N_MODES + 1, D)), stamp(1)))
    cases['too_large'] = ('motion', tokens.array_to_image(np.zeros((6 * N_MODES, D)), stamp(1)))
    msg = tokens.array_to_image(plan_token(False), stamp(1))
    msg.is_bigendian = 1
    cases['endianness'] = ('plan', msg)
    msg = tokens.array_to_image(plan_token(False), stamp(1))
    msg.step = 3
    cases['step'] = ('plan', msg)
    return good, cases


def test_bad_input_brakes_is_counted_and_never_gives_a_risk(rig_factory):
    # Each kind of bad message in turn against one node: a brake, the reason's own counter, an
    # ERROR diagnostic and a fault status, no risk; then the next valid frame is scored.
    rig = rig_factory(max_agents=4, timeout_s=30.0)
    _, cases = _bad_images()
    for n, (reason, (kind, bad)) in enumerate(cases.items()):
        rig.frame(2 * n, plan_token(False), motion_tokens(1))
        assert rig.client.spin_until(lambda: len(rig.risk) == n + 1, 10), (reason, rig.node.log())
        n_brake, n_status = len(rig.brake), len(rig.status)
        bad.header.stamp.sec, bad.header.stamp.nanosec = tokens.ns_to_stamp(stamp(2 * n + 1))
        if kind == 'plan':
            rig.plan_pub.publish(bad)
            rig.motion_pub.publish(tokens.array_to_image(motion_tokens(2), stamp(2 * n + 1)))
        else:
            rig.plan_pub.publish(tokens.array_to_image(plan_token(False), stamp(2 * n + 1)))
            rig.motion_pub.publish(bad)
        assert rig.client.spin_until(lambda: any(m.data for _, m in rig.brake[n_brake:]), 10), \
            (reason, rig.node.log())
        assert rig.client.spin_until(
            lambda: diagnostic_values(rig.diag[-1][1]).get(f'rejected_{reason}') == '1'
            and rig.last_diag().level == DiagnosticStatus.ERROR, 5), reason
        assert len(rig.risk) == n + 1, reason  # no risk value for the invalid frame
        fault = [m for _, m in rig.status[n_status:]
                 if m.status[0].level == DiagnosticStatus.ERROR]
        assert fault and diagnostic_values(fault[0])['fault'] == 'invalid', reason
    # The node survives them all and scores the next valid frame.
    rig.frame(2 * len(cases), plan_token(False), motion_tokens(1))
    assert rig.client.spin_until(
        lambda: len(rig.risk) == len(cases) + 1 and rig.brake[-1][1].data is False, 10), \
        rig.node.log()
    assert diagnostic_values(rig.diag[-1][1])['rejected'] == str(len(cases))


def test_stale_input_commands_the_brake_within_the_timeout(rig_factory):
    rig = rig_factory(timeout_s=0.5, stale_rate_hz=20.0)
    for i in range(3):
        rig.frame(i, plan_token(False), motion_tokens(1))
        rig.client.spin_for(0.05)
    rig.wait_frames(3)
    last_frame_s = rig.risk[-1][0]
    assert rig.brake[-1][1].data is False
    assert rig.client.spin_until(lambda: rig.brake[-1][1].data is True, 5)
    braked_after_s = rig.brake[-1][0] - last_frame_s
    assert 0.4 < braked_after_s < 0.5 + 0.2, braked_after_s  # timeout + one watchdog period
    rig.client.spin_for(0.5)
    repeats = [t for t, m in rig.brake if t > last_frame_s + 0.5 and m.data]
    assert len(repeats) >= 5  # repeated at the stale rate (20 Hz)
    assert rig.client.spin_until(lambda: rig.last_diag().level == DiagnosticStatus.STALE, 3)
    stale_status = [m for _, m in rig.status if m.status[0].level == DiagnosticStatus.STALE]
    assert stale_status and 'risk' not in diagnostic_values(stale_status[-1])


def test_stale_policy_release_is_honoured(rig_factory):
    rig = rig_factory(timeout_s=0.3, on_stale='release')
    assert rig.client.spin_until(lambda: len(rig.brake) >= 3, 5)  # no input at all yet
    assert all(m.data is False for _, m in rig.brake)


PUBLISHER = '''
import sys, time
import numpy as np
import rclpy
from rclpy.node import Node
from sensor_msgs.msg import Image
from riskmonitor_ros import tokens
rclpy.init()
node = Node('doomed_planner')
plan = node.create_publisher(Image, '/planner/plan_token', 10)
motion = node.create_publisher(Image, '/planner/motion_tokens', 10)
i = 0
while True:
    t = 1_700_000_000_000_000_000 + i * 50_000_000
    plan.publish(tokens.array_to_image(np.zeros((1, {d})), t))
    motion.publish(tokens.array_to_image(np.zeros((2 * {n_modes}, {d})), t))
    i += 1
    time.sleep(0.05)
'''


def test_killed_publisher_process_makes_the_node_brake(rig_factory):
    rig = rig_factory(timeout_s=0.5)
    planner = subprocess.Popen([sys.executable, '-c', PUBLISHER.format(d=D, n_modes=N_MODES)],
                               env=ros_env(rig.domain))
    try:
        rig.wait_frames(10, timeout_s=30)
        assert rig.brake[-1][1].data is False
    finally:
        planner.kill()
        planner.wait()
    killed_s = time.monotonic()
    assert rig.client.spin_until(lambda: rig.brake[-1][1].data is True, 5)
    assert rig.brake[-1][0] - killed_s < 0.5 + 0.3


def _set(rig, **values):
    client = AsyncParameterClient(rig.client.node, 'riskmonitor')
    assert client.wait_for_services(timeout_sec=10.0)
    future = client.set_parameters([Parameter(k, value=v) for k, v in values.items()])
    assert rig.client.spin_until(future.done, 10)
    return [r.successful for r in future.result().results]


def _get(rig, name):
    client = AsyncParameterClient(rig.client.node, 'riskmonitor')
    future = client.get_parameters([name])
    assert rig.client.spin_until(future.done, 10)
    return Parameter.from_parameter_msg(ParameterMsg(name=name, value=future.result().values[0]))


def test_runtime_parameter_changes_are_validated_and_take_effect(rig_factory):
    rig = rig_factory(min_hold_s=0.0, timeout_s=30.0)
    assert _get(rig, 'threshold').value == pytest.approx(0.5)  # the checkpoint's default
    rig.frame(0, plan_token(True), motion_tokens(1))  # risk 0.993
    rig.wait_frames(1)
    assert rig.brake[-1][1].data is True
    assert _set(rig, threshold=1.5) == [False]   # out of range
    assert _set(rig, on_stale='dance') == [False]
    assert _set(rig, hysteresis=1.0) == [False]  # a share of the threshold: under 1
    assert _set(rig, checkpoint='/elsewhere.safetensors') == [False]  # read-only
    assert _set(rig, threshold=0.999, hysteresis=0.0) == [True, True]
    assert _get(rig, 'threshold').value == pytest.approx(0.999)
    rig.frame(1, plan_token(True), motion_tokens(1))
    rig.wait_frames(2)
    assert rig.brake[-1][1].data is False  # 0.993 is now under the threshold


def test_disable_and_enable_at_runtime(rig_factory):
    rig = rig_factory(timeout_s=0.5)
    call = _enable_caller(rig)
    assert call(False).success
    disabled_s = time.monotonic()
    assert rig.client.spin_until(lambda: rig.brake and rig.brake[-1][1].data is False, 5)
    rig.frame(0, plan_token(True), motion_tokens(1))
    rig.client.spin_for(1.5)  # longer than the timeout: disabled means no stale brake either
    assert not rig.risk
    assert all(m.data is False for t, m in rig.brake if t > disabled_s)
    assert rig.last_diag().level == DiagnosticStatus.WARN
    assert rig.last_diag().message == 'disabled'
    assert call(True).success
    rig.frame(1, plan_token(False), motion_tokens(1))
    assert rig.client.spin_until(lambda: len(rig.risk) == 1, 10)


def test_backward_time_jump_resets_pairing_instead_of_stalling(rig_factory):
    rig = rig_factory(timeout_s=30.0)
    for i in range(100, 103):
        rig.frame(i, plan_token(False), motion_tokens(1))
    assert rig.client.spin_until(lambda: len(rig.risk) == 3, 10)
    for i in range(0, 3):  # the bag loops: stamps 10 s earlier
        rig.frame(i, plan_token(False), motion_tokens(1))
    assert rig.client.spin_until(lambda: len(rig.risk) == 6, 10), rig.node.log()
    assert rig.client.spin_until(
        lambda: diagnostic_values(rig.diag[-1][1])['resets'] == '1', 5)


@pytest.mark.parametrize('content', [None, b'not a safetensors file'])
def test_bad_checkpoint_is_one_clear_error_and_exit_code_1(tmp_path, content):
    path = tmp_path / 'broken.safetensors'
    if content is not None:
        path.write_bytes(content)
    result = subprocess.run(
        [sys.executable, '-m', 'riskmonitor_ros.node', '--ros-args', '-p',
         f'checkpoint:={path}'], env=ros_env(next_domain_id()), capture_output=True, text=True,
        timeout=60)
    assert result.returncode == 1
    assert 'broken.safetensors' in result.stderr and 'Traceback' not in result.stderr


@pytest.mark.parametrize('params,message', [
    (['backend:=tensorrt'], "backend must be one of ('torch', 'onnxruntime'), got 'tensorrt'"),
    (['backend:=onnxruntime', 'checkpoint:={junk}'], 'junk.onnx: not a readable ONNX file'),
    (['checkpoint:={junk}'], 'junk.onnx: an ONNX export runs under backend onnxruntime')])
def test_bad_backend_or_model_file_is_one_clear_error(tmp_path, params, message):
    junk = tmp_path / 'junk.onnx'
    junk.write_bytes(b'not an onnx model')
    args = [a for p in params for a in ('-p', p.format(junk=junk))]
    result = subprocess.run([sys.executable, '-m', 'riskmonitor_ros.node', '--ros-args', *args],
                            env=ros_env(next_domain_id()), capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 1, result.stderr
    assert message in result.stderr and 'Traceback' not in result.stderr
    assert len([line for line in result.stderr.splitlines() if 'FATAL' in line]) == 1


def test_bad_precision_is_one_clear_error_and_exit_code_1():
    result = subprocess.run(
        [sys.executable, '-m', 'riskmonitor_ros.node', '--ros-args', '-p', 'precision:=fp16'],
        env=ros_env(next_domain_id()), capture_output=True, text=True, timeout=60)
    assert result.returncode == 1
    assert "precision must be one of ('auto', 'fp32', 'bf16') under backend torch, got 'fp16'" \
        in result.stderr
    assert 'Traceback' not in result.stderr


REPO = Path(__file__).resolve().parents[2]
OK, WARN, ERROR, STALE = (DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR,
                          DiagnosticStatus.STALE)


def _level(entry):
    return entry[1].status[0].level


def _diag_value(rig, key):
    return diagnostic_values(rig.diag[-1][1]).get(key) if rig.diag else None


def _publish_invalid(rig, i):
    """Publish frame i with a NaN in its plan token (refused as non_finite)."""
    plan = tokens.array_to_image(plan_token(False), stamp(i))
    data = np.frombuffer(bytes(plan.data), '<f4').copy()
    data[0] = np.nan
    plan.data = data.tobytes()
    rig.plan_pub.publish(plan)
    rig.motion_pub.publish(tokens.array_to_image(motion_tokens(1), stamp(i)))


def _feed_until(rig, predicate, first, pubs=None, timeout_s=10.0):
    """Publish safe frames first, first + 1, ... every 0.1 s until predicate(); return the next
    frame index if it came true in time, else None."""
    plan_pub, motion_pub = pubs or (rig.plan_pub, rig.motion_pub)
    deadline = time.monotonic() + timeout_s
    i = first
    while time.monotonic() < deadline:
        publish_frame(plan_pub, motion_pub, stamp(i), plan_token(False), motion_tokens(1))
        i += 1
        if rig.client.spin_until(predicate, 0.1):
            return i
    return i if predicate() else None


def _stale_after_frame(rig, start):
    """Return the first frame status of rig.status[start:] and the STALE statuses after it."""
    entries = rig.status[start:]
    for k, entry in enumerate(entries):
        if _level(entry) in (OK, WARN):
            return entry, [e for e in entries[k + 1:] if _level(e) == STALE]
    return None, []


def _get_all(rig, names):
    client = AsyncParameterClient(rig.client.node, 'riskmonitor')
    assert client.wait_for_services(timeout_sec=10.0)
    future = client.get_parameters(names)
    assert rig.client.spin_until(future.done, 10)
    return {name: Parameter.from_parameter_msg(ParameterMsg(name=name, value=value)).value
            for name, value in zip(names, future.result().values)}


def _enable_caller(rig):
    client = rig.client.node.create_client(SetBool, f'{NODE}/enable')
    assert client.wait_for_service(timeout_sec=10)

    def call(flag):
        future = client.call_async(SetBool.Request(data=flag))
        assert rig.client.spin_until(future.done, 10)
        return future.result()
    return call


def test_on_invalid_ignore_counts_the_message_and_keeps_the_last_command(rig_factory):
    rig = rig_factory(on_invalid='ignore', timeout_s=30.0)
    rig.frame(0, plan_token(False), motion_tokens(1))
    rig.wait_frames(1)
    _publish_invalid(rig, 1)
    assert rig.client.spin_until(lambda: _diag_value(rig, 'rejected_non_finite') == '1', 5), \
        rig.node.log()
    rig.frame(2, plan_token(False), motion_tokens(1))
    rig.wait_frames(2)
    # One writer per topic, reliable: a brake or fault status for the refused message would
    # have arrived between the two frames'.
    assert [m.data for _, m in rig.brake] == [False, False]
    assert [_level(e) for e in rig.status] == [OK, OK]
    assert _diag_value(rig, 'rejected') == '1'


@pytest.mark.parametrize('on_stale, after_braking, after_released', [
    ('brake', True, True), ('hold', True, False), ('release', False, False)])
def test_stale_command_follows_on_stale_after_scored_frames(rig_factory, on_stale,
                                                            after_braking, after_released):
    rig = rig_factory(timeout_s=0.5, stale_rate_hz=20.0, min_hold_s=0.0, on_stale=on_stale)
    # A risky frame engages the brake, a safe one releases it; then inputs go stale each time.
    for i, (risky, expected) in enumerate([(True, after_braking), (False, after_released)]):
        start = len(rig.status)
        rig.frame(i, plan_token(risky), motion_tokens(1))

        def stale_brakes():
            frame, stale = _stale_after_frame(rig, start)
            # Earlier commands were sent before the frame; stale ones come 0.5 s after it.
            later = [m.data for t, m in rig.brake if frame and t > frame[0] + 0.3]
            return frame, stale, later
        assert rig.client.spin_until(
            lambda: len(stale_brakes()[1]) >= 3 and len(stale_brakes()[2]) >= 3, 10), \
            rig.node.log()
        frame, stale, later = stale_brakes()
        assert diagnostic_values(frame[1])['brake'] == str(risky).lower()
        assert {diagnostic_values(m)['brake'] for _, m in stale} == {str(expected).lower()}
        assert set(later) == {expected}, (on_stale, i)


def test_diagnostics_and_status_recover_from_invalid_input(rig_factory):
    rig = rig_factory(timeout_s=30.0)
    rig.frame(0, plan_token(False), motion_tokens(1))
    rig.wait_frames(1)
    _publish_invalid(rig, 1)
    assert rig.client.spin_until(lambda: rig.last_diag().level == ERROR, 5), rig.node.log()
    error_at = max(k for k, e in enumerate(rig.status) if _level(e) == ERROR)
    assert rig.brake[-1][1].data is True

    def recovered():
        return (rig.last_diag().level == OK and len(rig.status) > error_at + 1
                and rig.brake[-1][1].data is False)
    assert _feed_until(rig, recovered, first=2), rig.node.log()
    after = rig.status[error_at + 1:]
    assert {_level(e) for e in after} == {OK}
    assert all('risk' in diagnostic_values(m) for _, m in after)
    assert _diag_value(rig, 'rejected') == '1' and int(_diag_value(rig, 'frames')) >= 2


def test_diagnostics_and_status_recover_from_stale_input(rig_factory):
    rig = rig_factory(timeout_s=1.0)  # stale from start-up: no frame yet
    assert rig.client.spin_until(
        lambda: rig.last_diag().level == STALE and rig.status and _level(rig.status[-1]) == STALE
        and rig.brake and rig.brake[-1][1].data is True, 10), rig.node.log()
    stale_at = len(rig.status)

    def recovered():
        return (rig.last_diag().level == OK and _level(rig.status[-1]) == OK
                and rig.brake[-1][1].data is False)
    following = _feed_until(rig, recovered, first=0)
    assert following, rig.node.log()
    first_frame = next(k for k, e in enumerate(rig.status) if k >= stale_at and _level(e) == OK)
    settled = len(rig.status) + 5
    assert _feed_until(rig, lambda: len(rig.status) >= settled, first=following), \
        rig.node.log()
    # Frames every 0.1 s, timeout 1 s: no fault status once frames flow again.
    assert {_level(e) for e in rig.status[first_frame:]} == {OK}
    assert rig.last_diag().message == 'ok' and int(_diag_value(rig, 'frames')) >= 1


def test_runtime_timeout_s_and_on_stale_take_effect(rig_factory):
    rig = rig_factory(timeout_s=30.0, min_hold_s=0.0)
    rig.frame(0, plan_token(True), motion_tokens(1))
    rig.wait_frames(1)
    assert rig.brake[-1][1].data is True
    assert _set(rig, on_stale='release') == [True]
    start, set_at = len(rig.status), time.monotonic()
    assert _set(rig, timeout_s=0.5) == [True]  # 30 s would not go stale within the wait
    assert rig.client.spin_until(
        lambda: len([e for e in rig.status[start:] if _level(e) == STALE]) >= 3
        and rig.last_diag().level == STALE, 10), rig.node.log()
    stale = [m for _, m in rig.status[start:]]
    assert {m.status[0].level for m in stale} == {STALE}
    assert {diagnostic_values(m)['brake'] for m in stale} == {'false'}  # released, not braked
    assert {m.data for t, m in rig.brake if t > set_at} == {False}


def test_runtime_engage_frames_and_min_hold_s_take_effect(rig_factory):
    rig = rig_factory(engage_frames=1, min_hold_s=0.0, timeout_s=30.0)
    assert _set(rig, engage_frames=2) == [True]
    assert _set(rig, min_hold_s=0.25) == [True]
    pattern = [1, 1, 0, 0, 0, 0]
    brakes, offline = _node_and_offline_brakes(
        rig, pattern, BrakeSettings(0.5, 0.1, engage_frames=2, min_hold_s=0.25))
    # Engaged at the second risky frame, held 0.25 s of stamps; before the change the first
    # frame would brake and the third release.
    assert brakes == offline == [False, True, True, True, False, False]


def test_runtime_on_invalid_takes_effect(rig_factory):
    rig = rig_factory(timeout_s=30.0)  # on_invalid: brake
    rig.frame(0, plan_token(False), motion_tokens(1))
    rig.wait_frames(1)
    assert _set(rig, on_invalid='ignore') == [True]
    _publish_invalid(rig, 1)
    assert rig.client.spin_until(lambda: _diag_value(rig, 'rejected_non_finite') == '1', 5)
    rig.frame(2, plan_token(False), motion_tokens(1))
    rig.wait_frames(2)
    assert [m.data for _, m in rig.brake] == [False, False]
    assert ERROR not in [_level(e) for e in rig.status]
    assert _set(rig, on_invalid='brake') == [True]
    _publish_invalid(rig, 3)
    assert rig.client.spin_until(
        lambda: rig.brake[-1][1].data is True and _level(rig.status[-1]) == ERROR, 10), \
        rig.node.log()


def test_runtime_sequence_gap_s_restarts_the_brake_policy(rig_factory):
    rig = rig_factory(engage_frames=2, min_hold_s=5.0, timeout_s=30.0)
    assert _get(rig, 'sequence_gap_s').value == pytest.approx(1.0)
    assert _set(rig, sequence_gap_s=0.0) == [False]  # out of range
    assert _set(rig, sequence_gap_s=0.15) == [True]
    # (frame index, risky): stamps 0.1 s apart, gaps of 0.3 s before frames 5 and 9.
    frames = [(0, 1), (1, 1), (2, 0), (5, 0), (6, 1), (9, 1), (10, 1)]
    for i, risky in frames:
        rig.frame(i, plan_token(risky), motion_tokens(1))
    rig.wait_frames(len(frames))
    brakes = [diagnostic_values(m)['brake'] == 'true' for m in rig.frame_statuses()]
    risks = [m.data for _, m in rig.risk]
    offline = brake_series(risks, [i * 0.1 for i, _ in frames],
                           BrakeSettings(0.5, 0.1, engage_frames=2, min_hold_s=5.0,
                                         sequence_gap_s=0.15))
    # The held brake is released after the first gap, the engage count restarts after the
    # second; with the 1 s default the brake would hold from frame 1 on.
    assert brakes == offline == [False, True, True, False, False, False, True]


def test_diagnostics_warn_while_disabled_and_ok_after_re_enable(rig_factory):
    rig = rig_factory(timeout_s=0.5, min_hold_s=5.0)
    call = _enable_caller(rig)
    rig.frame(0, plan_token(True), motion_tokens(1))
    rig.wait_frames(1)
    assert diagnostic_values(rig.frame_statuses()[0])['brake'] == 'true'  # held for 5 s
    assert call(False).success
    assert rig.client.spin_until(
        lambda: rig.brake[-1][1].data is False and rig.last_diag().level == WARN
        and _diag_value(rig, 'enabled') == 'false', 5), rig.node.log()
    assert rig.last_diag().message == 'disabled'
    assert call(True).success
    scored = len(rig.frame_statuses())
    assert _feed_until(
        rig, lambda: rig.last_diag().level == OK and _diag_value(rig, 'enabled') == 'true'
        and len(rig.frame_statuses()) > scored, first=1), rig.node.log()
    # The brake policy restarted: frame 1 is 0.1 s of stamps after the engaging frame 0.
    after = rig.frame_statuses()[scored:]
    assert {diagnostic_values(m)['brake'] for m in after} == {'false'}


def test_best_effort_qos_on_the_node_inputs_and_outputs(rig_factory):
    rig = rig_factory(qos_reliability='best_effort', timeout_s=30.0)
    node = rig.client.node
    outputs = {f'{NODE}/risk': Float32, f'{NODE}/brake': Bool, f'{NODE}/status': DiagnosticArray}

    def reliability():
        found = {t: node.get_publishers_info_by_topic(t) for t in [*outputs, '/diagnostics']}
        found.update({t: node.get_subscriptions_info_by_topic(t)
                      for t in (PLAN_TOPIC, MOTION_TOPIC)})
        return {t: [i.qos_profile.reliability for i in infos if i.node_name == 'riskmonitor']
                for t, infos in found.items()}
    assert rig.client.spin_until(lambda: all(reliability().values()), 10), reliability()
    best_effort, reliable = ReliabilityPolicy.BEST_EFFORT, ReliabilityPolicy.RELIABLE
    # The brake keeps its own QoS (brake_qos_*), reliable by default; a best-effort
    # subscription matches it too.
    assert reliability() == {**{t: [best_effort] for t in [*outputs, PLAN_TOPIC, MOTION_TOPIC]},
                             f'{NODE}/brake': [reliable], '/diagnostics': [reliable]}
    qos = QoSProfile(depth=10, reliability=best_effort)
    for topic, msg_type in outputs.items():
        rig.client.record(msg_type, topic, qos)  # into rig.risk, rig.brake, rig.status
    pubs = (node.create_publisher(Image, PLAN_TOPIC, qos),
            node.create_publisher(Image, MOTION_TOPIC, qos))
    # A best-effort publisher matches a best-effort subscription only.
    assert rig.client.spin_until(lambda: all(p.get_subscription_count() for p in pubs), 10)
    assert _feed_until(rig, lambda: rig.risk and rig.brake and rig.frame_statuses(), first=0,
                       pubs=pubs), rig.node.log()
    assert rig.risk[0][1].data < 0.5 and rig.brake[0][1].data is False


def _checkpoint_with_threshold(path, threshold):
    """Write the controlled checkpoint with another recorded threshold."""
    model, _ = load_checkpoint(controlled_checkpoint(path))
    save_checkpoint(path, model, threshold, {'purpose': 'test'})
    return path


def test_the_packaged_config_file_sets_the_node_parameters(rig_factory, tmp_path):
    config = REPO / 'config' / 'riskmonitor.yaml'
    shipped = yaml.safe_load(config.read_text())['riskmonitor']['ros__parameters']
    ckpt = _checkpoint_with_threshold(tmp_path / 'ctl_t03.safetensors', 0.3)
    rig = rig_factory(ckpt, extra_args=['--params-file', str(config)])
    names = sorted(set(shipped) - {'checkpoint'})  # the rig's -p checkpoint overrides the file
    assert _get_all(rig, names) == {name: shipped[name] for name in names}
    assert shipped['threads'] == 1  # the declared default is 0: the file was loaded
    threshold = read_checkpoint_info(ckpt).threshold  # the file sets none: the checkpoint's
    assert _get(rig, 'threshold').value == pytest.approx(threshold) == 0.3
    rig.frame(0, plan_token(False), motion_tokens(1))
    rig.wait_frames(1)
    status = diagnostic_values(rig.frame_statuses()[0])
    assert status['brake'] == 'false' and status['threshold'] == '0.300000'
    assert rig.risk[0][1].data < threshold
    assert any(m.data is False for _, m in rig.brake)  # the frame's command, among stale brakes


class _Recorded:
    """A stand-in for a launch class: keeps its constructor arguments."""

    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


def _launch_stand_ins(monkeypatch, share_dir):
    """Put minimal launch, launch_ros and ament_index_python modules into sys.modules."""
    asked = []

    class LaunchDescription(_Recorded):
        def __init__(self, initial_entities=None, *, deprecated_reason=None):
            super().__init__(initial_entities)
            self.entities = list(initial_entities or [])

    class DeclareLaunchArgument(_Recorded):
        def __init__(self, name, *, default_value=None, description=None, choices=None):
            super().__init__(name, default_value=default_value, description=description)
            self.name, self.default_value = name, default_value

    class LaunchConfiguration(_Recorded):
        def __init__(self, variable_name, *, default=None):
            super().__init__(variable_name, default=default)
            self.variable_name = variable_name

    class Node(_Recorded):
        def __init__(self, *, executable, package=None, name=None, namespace=None,
                     parameters=None, remappings=None, **kwargs):
            super().__init__(executable=executable, package=package, name=name,
                             namespace=namespace, parameters=parameters,
                             remappings=remappings, **kwargs)

    class IncludeLaunchDescription(_Recorded):
        def __init__(self, launch_description_source, *, launch_arguments=None):
            super().__init__(launch_description_source, launch_arguments=launch_arguments)
            self.source = launch_description_source

    class PythonLaunchDescriptionSource(_Recorded):
        def __init__(self, launch_file_path):
            super().__init__(launch_file_path)
            self.path = launch_file_path

    def get_package_share_directory(package):
        asked.append(package)
        return str(share_dir)
    modules = {
        'launch': {'LaunchDescription': LaunchDescription},
        'launch.actions': {'DeclareLaunchArgument': DeclareLaunchArgument,
                           'IncludeLaunchDescription': IncludeLaunchDescription},
        'launch.launch_description_sources': {
            'PythonLaunchDescriptionSource': PythonLaunchDescriptionSource},
        'launch.substitutions': {'LaunchConfiguration': LaunchConfiguration},
        'launch_ros': {},
        'launch_ros.actions': {'Node': Node},
        'ament_index_python': {},
        'ament_index_python.packages': {
            'get_package_share_directory': get_package_share_directory},
    }
    for name, attrs in modules.items():
        module = types.ModuleType(name)
        module.__dict__.update(attrs)
        monkeypatch.setitem(sys.modules, name, module)
    return types.SimpleNamespace(asked=asked, Node=Node, LaunchDescription=LaunchDescription,
                                 DeclareLaunchArgument=DeclareLaunchArgument,
                                 LaunchConfiguration=LaunchConfiguration,
                                 IncludeLaunchDescription=IncludeLaunchDescription)


def test_launch_file_starts_the_node_as_the_readme_says(monkeypatch):
    # The installed share directory has the source tree's launch/ and config/ (setup.py).
    fake = _launch_stand_ins(monkeypatch, share_dir=REPO)
    launch_file = REPO / 'launch' / 'riskmonitor_launch.py'
    description = runpy.run_path(str(launch_file))['generate_launch_description']()
    assert isinstance(description, fake.LaunchDescription)
    assert fake.asked == ['riskmonitor_ros']
    arguments = [e for e in description.entities if isinstance(e, fake.DeclareLaunchArgument)]
    nodes = [e for e in description.entities if isinstance(e, fake.Node)]
    assert len(arguments) + len(nodes) == len(description.entities) and len(nodes) == 1
    config = os.path.join(str(REPO), 'config', 'riskmonitor.yaml')
    geometry = ('plan_waypoints', 'agent_trajectories', 'mode_scores', 'agent_boxes')
    assert {a.name: a.default_value for a in arguments} == {
        'config': config, 'plan_token_topic': '/planner/plan_token',
        'motion_tokens_topic': '/planner/motion_tokens',
        **{f'{k}_topic': f'/planner/{k}' for k in geometry}, 'respawn': 'true'}
    assert Path(config).is_file()
    node = nodes[0].kwargs
    assert (node['package'], node['executable'], node['name']) == (
        'riskmonitor_ros', 'riskmonitor_node', 'riskmonitor')
    scripts = {e.name: e.value for e in entry_points(group='console_scripts')}
    assert scripts['riskmonitor_node'] == 'riskmonitor_ros.node:main'
    assert node['namespace'] is None
    # Respawned when it dies; the delay a float, as Jazzy's launch needs it.
    assert node['respawn'].variable_name == 'respawn'
    assert type(node['respawn_delay']) is float and 0 < node['respawn_delay'] <= 2
    (params,) = node['parameters']
    assert isinstance(params, fake.LaunchConfiguration) and params.variable_name == 'config'
    remaps = {source: target.variable_name for source, target in node['remappings']}
    assert remaps == {'plan_token': 'plan_token_topic', 'motion_tokens': 'motion_tokens_topic',
                      **{k: f'{k}_topic' for k in geometry}}
    assert all(isinstance(t, fake.LaunchConfiguration) for _, t in node['remappings'])


def test_the_planner_with_monitor_launch_file_pairs_sim_drive_and_the_node(monkeypatch):
    # The quick start's second example as a launch file: the node's own launch file included,
    # and the live planner with arguments its executable accepts.
    from riskmonitor_bench.cli.sim import drive_parser
    from riskmonitor_bench.sim import drive

    fake = _launch_stand_ins(monkeypatch, share_dir=REPO)
    launch_file = REPO / 'launch' / 'planner_with_monitor_launch.py'
    description = runpy.run_path(str(launch_file))['generate_launch_description']()
    entities = description.entities
    arguments = {e.name: e.default_value for e in entities
                 if isinstance(e, fake.DeclareLaunchArgument)}
    (include,) = [e for e in entities if isinstance(e, fake.IncludeLaunchDescription)]
    (planner,) = [e for e in entities if isinstance(e, fake.Node)]
    assert Path(include.source.path) == REPO / 'launch' / 'riskmonitor_launch.py'
    included = runpy.run_path(include.source.path)['generate_launch_description']()
    (node,) = [e for e in included.entities if isinstance(e, fake.Node)]
    assert node.kwargs['executable'] == 'riskmonitor_node'
    kwargs = planner.kwargs
    assert (kwargs['package'], kwargs['executable'], kwargs['name']) == (
        'riskmonitor_ros', 'riskmonitor_sim_planner', 'sim_planner')
    scripts = {e.name: e.value for e in entry_points(group='console_scripts')}
    assert scripts['riskmonitor_sim_planner'] == 'riskmonitor_bench.cli.sim:drive_main'
    # The arguments, with each launch argument at its default, parse as the executable's, and
    # the planner publishes on the topics the node's launch file remaps the node to.
    argv = [arguments[a.variable_name] if isinstance(a, fake.LaunchConfiguration) else a
            for a in kwargs['arguments']]
    parsed = drive_parser().parse_args(argv)
    assert (parsed.runs, parsed.set_name, parsed.rate, parsed.show) == (3, 'critical', 1.0, True)
    node_defaults = {e.name: e.default_value for e in included.entities
                     if isinstance(e, fake.DeclareLaunchArgument)}
    assert {k: node_defaults[f'{k}_topic'] for k in drive.PLANNER_TOPICS} == drive.PLANNER_TOPICS


def _horizon_checkpoint(path, seed=0):
    """Write a randomly initialised RiskMonitor checkpoint with 1, 2 and 3 s horizons."""
    import torch

    from riskmonitor_ros.model import build_model, ModelConfig

    torch.manual_seed(seed)
    cfg = ModelConfig(d=D, n_modes=N_MODES, n_members=3, n_heads=4, ffn_dim=32, hidden_dim=16,
                      horizon_steps=(2, 4, 6))
    save_checkpoint(path, build_model(cfg), 0.5, {'purpose': 'test'})
    return path


def test_time_to_collision_horizons_warning_and_graded_brake(tmp_path):
    # ~/risk_horizons carries P(collision within 1, 2, 3 s) with the frame's stamp; ~/warning
    # follows the whole plan's risk at warning_threshold and, graded, ~/brake the 1 s horizon's
    # risk at threshold, both through the node's brake policy.
    ckpt = _horizon_checkpoint(tmp_path / 'horizons.safetensors')
    scorer = RiskScorer(ckpt, precision='fp32')
    assert scorer.horizons_s == (1.0, 2.0, 3.0)
    frames = [(np.random.default_rng(i).normal(size=(1, D)).astype(np.float32),
               motion_tokens(1 + i % 3, seed=i)) for i in range(8)]  # within QoS depth 10
    expected = [scorer.score_all(p[0], m) for p, m in frames]
    risks = np.array([r for r, _, _ in expected])
    horizons = np.array([h for _, _, h in expected])
    assert np.all(np.diff(horizons, axis=1) >= -1e-7)  # monotone in the horizon
    assert np.allclose(horizons[:, -1], risks, atol=1e-6)  # the 3 s horizon is the plan's
    # The warning engages after the first two frames, the brake at the 1 s horizon's median.
    threshold, warning_threshold = float(np.median(horizons[:, 0])), float(risks[:2].max()) + 1e-6
    rig = Rig(tmp_path, ckpt, timeout_s=30.0, precision='fp32', threshold=threshold,
              warning_threshold=warning_threshold, brake_horizon_s=1.0)
    try:
        # Recorders before the node is ready, as the rig's own: discovered with them.
        warning = rig.client.record(Bool, f'{NODE}/warning')
        risk_horizons = rig.client.record(Image, f'{NODE}/risk_horizons')
        rig.wait_ready()
        assert rig.client.spin_until(
            lambda: rig.client.node.count_publishers(f'{NODE}/risk_horizons') > 0
            and rig.client.node.count_publishers(f'{NODE}/warning') > 0, 10)
        for i, (plan, motion) in enumerate(frames):
            rig.frame(i, plan, motion)
        assert rig.client.spin_until(lambda: len(risk_horizons) == len(frames)
                                     and len(warning) == len(frames), 10), (
            len(rig.risk), len(risk_horizons), len(warning), rig.node.log())
    finally:
        assert rig.close() == 0, rig.node.log()
    got = np.stack([tokens.image_to_array(m) for _, m in risk_horizons])[:, 0]
    assert got == pytest.approx(horizons, abs=1e-6)
    assert [tokens.stamp_to_ns(m.header.stamp) for _, m in risk_horizons] == [
        stamp(i) for i in range(len(frames))]
    times = np.array([stamp(i) for i in range(len(frames))]) * 1e-9
    expect_warning = brake_series(risks, times, BrakeSettings(threshold=warning_threshold))
    expect_brake = brake_series(horizons[:, 0], times, BrakeSettings(threshold=threshold))
    assert [m.data for _, m in warning] == list(expect_warning)
    assert [m.data for _, m in rig.brake] == list(expect_brake)
    assert any(expect_brake) and any(expect_warning) and not all(expect_warning)
    assert expect_brake != expect_warning  # graded: two signals, not one
    values = diagnostic_values(rig.frame_statuses()[0])
    assert float(values['risk_within_1s']) == pytest.approx(horizons[0, 0], abs=1e-6)
    assert values['warning'] == str(expect_warning[0]).lower()


def test_brake_horizon_the_checkpoint_lacks_is_one_clear_error(tmp_path):
    ckpt = riskmonitor_checkpoint(tmp_path / 'rm.safetensors')
    result = subprocess.run(
        [sys.executable, '-m', 'riskmonitor_ros.node', '--ros-args', '-p',
         f'checkpoint:={ckpt}', '-p', 'brake_horizon_s:=1.0'],
        env=ros_env(next_domain_id()), capture_output=True, text=True, timeout=60)
    assert result.returncode == 1
    assert 'brake_horizon_s = 1.0: the checkpoint has no time-to-collision horizons' in \
        result.stderr
    assert 'Traceback' not in result.stderr


@pytest.mark.parametrize('durability', ['transient_local', 'volatile'])
def test_a_late_subscriber_gets_the_current_brake_command(rig_factory, durability):
    # Autoware's vehicle_cmd_gate convention, the default: a controller that subscribes after
    # the last command still receives it (transient_local, keep last 1); volatile does not.
    rig = rig_factory(timeout_s=60.0, brake_qos_durability=durability)
    rig.frame(0, plan_token(True), motion_tokens(1))
    rig.wait_frames(1)
    assert rig.brake[-1][1].data is True
    late = Client(rig.domain, 'late_controller')
    try:
        qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL
                         if durability == 'transient_local' else DurabilityPolicy.VOLATILE)
        got = late.record(Bool, f'{NODE}/brake', qos)
        assert late.spin_until(lambda: late.node.count_publishers(f'{NODE}/brake') > 0, 10)
        if durability == 'transient_local':
            assert late.spin_until(lambda: got, 5), rig.node.log()
            assert [m.data for _, m in got] == [True]  # the current command, once (depth 1)
        else:
            late.spin_for(2.0)
            assert got == []  # nothing was published after it joined
        infos = late.node.get_publishers_info_by_topic(f'{NODE}/brake')
        # (Discovery does not carry the history depth.)
        assert [(i.qos_profile.durability, i.qos_profile.reliability) for i in infos] == [
            (qos.durability, ReliabilityPolicy.RELIABLE)]
    finally:
        late.close()


def test_diagnostics_report_the_planner_rate_and_warn_outside_its_tolerance(rig_factory):
    rig = rig_factory(expected_rate_hz=10.0, rate_tolerance=0.3, rate_window_s=2.0)

    def feed(rate_hz, seconds, first):
        for i in range(first, first + int(rate_hz * seconds)):
            rig.frame(i, plan_token(False), motion_tokens(1))
            rig.client.spin_for(1.0 / rate_hz)
        return first + int(rate_hz * seconds)
    i = feed(10.0, 3.0, 0)
    levels = [(m.status[0].level, m.status[0].message) for _, m in rig.diag[-2:]]
    assert (OK, 'ok') in levels, levels
    assert 7.0 <= float(_diag_value(rig, 'frame_rate_hz')) <= 13.0
    assert _diag_value(rig, 'expected_rate_hz') == '10'
    feed(3.0, 3.5, i)  # 3 Hz against 10 +/- 30 %: too slow, and not stale (timeout 1 s)
    last = rig.last_diag()
    assert last.level == WARN and 'planner frame rate' in last.message, last.message
    assert float(_diag_value(rig, 'frame_rate_hz')) < 7.0
