"""riskmonitor_node over real rclpy and Fast DDS: the node, the test client and publishers in
separate processes, each test on its own ROS domain."""
from pathlib import Path
import subprocess
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import numpy as np
import pytest
from rcl_interfaces.msg import Parameter as ParameterMsg
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from ros_harness import (Client, controlled_checkpoint, D, diagnostic_values, motion_tokens,
                         MOTION_TOPIC, N_MODES, next_domain_id, PLAN_TOPIC, plan_token,
                         publish_frame, riskmonitor_checkpoint, ros_env, stamp, start_node)
from sensor_msgs.msg import Image
from std_msgs.msg import Bool, Float32
from std_srvs.srv import SetBool

from riskmonitor_ros import tokens
from riskmonitor_ros.brake import brake_series, BrakeSettings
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


@pytest.mark.parametrize('precision', ['fp32', 'bf16'])
def test_scores_paired_frames_like_the_offline_scorer(rig_factory, tmp_path, precision):
    ckpt = riskmonitor_checkpoint(tmp_path / 'rm.safetensors')
    rig = rig_factory(ckpt, timeout_s=30.0, precision=precision)
    agents = [3, 0, 1, 5]
    frames = [(np.random.default_rng(i).normal(size=(1, D)).astype(np.float32),
               motion_tokens(n, seed=i)) for i, n in enumerate(agents)]
    for i, (plan, motion) in enumerate(frames):
        rig.frame(i, plan, motion)
    assert rig.client.spin_until(lambda: len(rig.frame_statuses()) == len(frames), 10), \
        rig.node.log()
    scorer = RiskScorer(ckpt, precision=precision)
    expected = [scorer.score(p[0], m) for p, m in frames]
    assert [m.data for _, m in rig.risk] == pytest.approx([r for r, _ in expected], abs=1e-6)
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
    for i, risky in enumerate(pattern):
        rig.frame(i, plan_token(risky), motion_tokens(1))
    rig.wait_frames(len(pattern))
    brakes = [diagnostic_values(m)['brake'] == 'true' for m in rig.frame_statuses()]
    risks = [m.data for _, m in rig.risk]
    offline = brake_series(risks, [i * 0.1 for i in range(len(pattern))],
                           BrakeSettings(0.5, 0.0, engage_frames=1, min_hold_s=0.5))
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


@pytest.mark.parametrize('reason', ['encoding', 'non_finite', 'width', 'shape', 'too_large',
                                    'endianness', 'step'])
def test_bad_input_brakes_is_counted_and_never_gives_a_risk(rig_factory, reason):
    rig = rig_factory(max_agents=4, timeout_s=30.0)
    rig.frame(0, plan_token(False), motion_tokens(1))
    assert rig.client.spin_until(lambda: len(rig.risk) == 1, 10), rig.node.log()
    good_motion, cases = _bad_images()
    kind, bad = cases[reason]
    n_brake = len(rig.brake)
    if kind == 'plan':
        rig.plan_pub.publish(bad)
        rig.motion_pub.publish(good_motion)
    else:
        rig.plan_pub.publish(tokens.array_to_image(plan_token(False), stamp(1)))
        rig.motion_pub.publish(bad)
    assert rig.client.spin_until(lambda: any(m.data for _, m in rig.brake[n_brake:]), 10), \
        rig.node.log()
    assert rig.client.spin_until(
        lambda: diagnostic_values(rig.diag[-1][1])[f'rejected_{reason}'] == '1', 5)
    assert rig.last_diag().level == DiagnosticStatus.ERROR
    assert len(rig.risk) == 1  # no risk value for the invalid frame
    fault = [m for _, m in rig.status if m.status[0].level == DiagnosticStatus.ERROR]
    assert fault and diagnostic_values(fault[0])['fault'] == 'invalid'
    # The node survives and scores the next valid frame.
    rig.frame(2, plan_token(False), motion_tokens(1))
    assert rig.client.spin_until(
        lambda: len(rig.risk) == 2 and rig.brake[-1][1].data is False, 10), rig.node.log()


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
    assert _set(rig, hysteresis=0.9) == [False]  # more than the threshold
    assert _set(rig, checkpoint='/elsewhere.safetensors') == [False]  # read-only
    assert _set(rig, threshold=0.999, hysteresis=0.0) == [True, True]
    assert _get(rig, 'threshold').value == pytest.approx(0.999)
    rig.frame(1, plan_token(True), motion_tokens(1))
    rig.wait_frames(2)
    assert rig.brake[-1][1].data is False  # 0.993 is now under the threshold


def test_disable_and_enable_at_runtime(rig_factory):
    rig = rig_factory(timeout_s=0.5)
    client = rig.client.node.create_client(SetBool, f'{NODE}/enable')
    assert client.wait_for_service(timeout_sec=10)

    def call(flag):
        future = client.call_async(SetBool.Request(data=flag))
        assert rig.client.spin_until(future.done, 10)
        return future.result()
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


def test_bad_precision_is_one_clear_error_and_exit_code_1():
    result = subprocess.run(
        [sys.executable, '-m', 'riskmonitor_ros.node', '--ros-args', '-p', 'precision:=fp16'],
        env=ros_env(next_domain_id()), capture_output=True, text=True, timeout=60)
    assert result.returncode == 1
    assert "precision must be one of ('auto', 'bf16', 'fp32'), got 'fp16'" in result.stderr
    assert 'Traceback' not in result.stderr


def test_the_packaged_config_file_loads(rig_factory, tmp_path):
    config = Path(__file__).resolve().parents[2] / 'config' / 'riskmonitor.yaml'
    rig = rig_factory(extra_args=['--params-file', str(config)])
    assert _get(rig, 'on_stale').value == 'brake'
    assert _get(rig, 'threads').value == 1
    assert _get(rig, 'threshold').value == pytest.approx(0.5)  # from the checkpoint
    rig.frame(0, plan_token(True), motion_tokens(1))
    rig.wait_frames(1)
    assert rig.brake[-1][1].data is True


def test_launch_file_names_the_node_config_and_topics():
    text = (Path(__file__).resolve().parents[2] / 'launch' / 'riskmonitor_launch.py'
            ).read_text()
    compile(text, 'riskmonitor_launch.py', 'exec')
    for needle in ("executable='riskmonitor_node'", "'riskmonitor.yaml'", "'/planner/plan_token'",
                   "'/planner/motion_tokens'", "('plan_token',", "('motion_tokens',"):
        assert needle in text
