"""`riskmonitor replay` and `riskmonitor record` as separate processes over real Fast DDS."""
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from rclpy.qos import QoSProfile
from ros_harness import Client, D, N_MODES, next_domain_id, ros_env
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Image
from std_srvs.srv import Trigger

from riskmonitor_ros import bag, tokens

T0 = 1_700_000_000_000_000_000
PERIOD_NS = 100_000_000  # 10 Hz frames
FRAMES = 20
WAIT = ('--wait-for', bag.PLAN_TOKEN_TOPIC, '--delay', '0.3')


def _write_bag(path, frames=FRAMES, chunk_size=1024 * 1024):
    rng = np.random.default_rng(0)
    with bag.BagWriter(path, custom_data={'riskmonitor.n_modes': str(N_MODES)},
                       chunk_size=chunk_size) as writer:
        for i in range(frames):
            stamp = T0 + i * PERIOD_NS
            writer.write_frame(stamp, {
                bag.PLAN_TOKEN_TOPIC: rng.normal(size=(1, D)),
                bag.MOTION_TOKENS_TOPIC: rng.normal(size=((i % 3) * N_MODES, D)),
                bag.COLLISION_LOSS_TOPIC: [[float(i % 4 == 0)]],
            })
    return path


@pytest.fixture
def token_bag(tmp_path):
    return _write_bag(tmp_path / 'tokens')


class Session:
    """A client on a fresh domain plus helpers to run CLI verbs there."""

    def __init__(self):
        self.domain = next_domain_id()
        self.client = Client(self.domain)
        self.procs = []

    def cli(self, *argv):
        env = {**ros_env(self.domain), 'PYTHONFAULTHANDLER': '1'}
        proc = subprocess.Popen([sys.executable, '-m', 'riskmonitor_ros.cli.main', *argv,
                                 '--quiet'], env=env, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True, stdin=subprocess.DEVNULL)
        self.procs.append(proc)
        return proc

    def raw(self, topic, msg_type=Image):
        box = []
        self.client.node.create_subscription(
            msg_type, topic, lambda data, info: box.append((time.monotonic(), data)),
            QoSProfile(depth=100), raw=True)
        return box

    def finish(self, proc, timeout=60):
        """Spin until proc exits, draining its pipes meanwhile (a full pipe would block it)."""
        output = []

        def exited():
            try:
                output.append(proc.communicate(timeout=0.01))
            except subprocess.TimeoutExpired:
                return False
            return True

        if not self.client.spin_until(exited, timeout):
            proc.send_signal(signal.SIGABRT)  # faulthandler prints every thread's stack
            _, err = proc.communicate(timeout=10)
            raise AssertionError(f'no exit within {timeout} s; its stderr:\n{err[-6000:]}')
        out, err = output[-1]
        return proc.returncode, out, err

    def close(self):
        for proc in self.procs:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        self.client.close()


@pytest.fixture
def session():
    s = Session()
    yield s
    s.close()


def test_replay_publishes_the_recorded_bytes_with_the_recorded_timing(session, token_bag):
    plan = session.raw(bag.PLAN_TOKEN_TOPIC)
    motion = session.raw(bag.MOTION_TOKENS_TOPIC)
    code, out, err = session.finish(session.cli('replay', str(token_bag), '--rate', '2',
                                                *WAIT))
    assert code == 0, err
    assert f'published {3 * FRAMES} messages' in out
    session.client.spin_for(0.3)
    recorded = {t: [m.data for m in bag.iter_raw(token_bag, t)] for t in
                (bag.PLAN_TOKEN_TOPIC, bag.MOTION_TOKENS_TOPIC)}
    assert [d for _, d in plan] == recorded[bag.PLAN_TOKEN_TOPIC]  # byte for byte
    assert [d for _, d in motion] == recorded[bag.MOTION_TOKENS_TOPIC]
    gaps = np.diff([t for t, _ in plan])
    assert np.median(gaps) == pytest.approx(0.05, abs=0.015)  # 0.1 s at rate 2
    assert [t for t, _ in plan][-1] - plan[0][0] == pytest.approx(0.95, abs=0.25)


def test_start_offset_duration_topics_exclude_and_remap(session, token_bag):
    plan = session.raw('/other/plan')
    motion = session.raw(bag.MOTION_TOKENS_TOPIC)
    loss = session.raw(bag.COLLISION_LOSS_TOPIC)
    code, _, err = session.finish(session.cli(
        'replay', str(token_bag), '--rate', '4', '--start-offset', '0.5',
        '--playback-duration', '0.75', '--exclude', bag.COLLISION_LOSS_TOPIC,
        '--remap', f'{bag.PLAN_TOKEN_TOPIC}:=/other/plan', '--wait-for', '/other/plan'))
    assert code == 0, err
    session.client.spin_for(0.3)
    stamps = [tokens.stamp_to_ns(_decode(d).header.stamp) for _, d in plan]
    # Bag time 0.5 s to 1.25 s: frames 5 .. 12.
    assert stamps == [T0 + i * PERIOD_NS for i in range(5, 13)]
    assert len(motion) == 8 and not loss
    only = session.raw(bag.PLAN_TOKEN_TOPIC)
    code, _, err = session.finish(session.cli('replay', str(token_bag), '--rate', '10',
                                              '--topics', bag.PLAN_TOKEN_TOPIC, *WAIT))
    assert code == 0, err
    session.client.spin_for(0.3)
    assert len(only) == FRAMES and len(motion) == 8


def _decode(data):
    from rclpy.serialization import deserialize_message
    return deserialize_message(data, Image)


def test_loop_plays_again_until_stopped(session, token_bag):
    plan = session.raw(bag.PLAN_TOKEN_TOPIC)
    proc = session.cli('replay', str(token_bag), '--rate', '10', '--loop',
                       *WAIT)
    assert session.client.spin_until(lambda: len(plan) >= 2 * FRAMES + 3, 30)
    proc.send_signal(signal.SIGINT)
    code, out, _ = session.finish(proc)
    assert code == 0 and 'loops' in out
    stamps = [tokens.stamp_to_ns(_decode(d).header.stamp) for _, d in plan]
    assert stamps[FRAMES] == T0 and stamps[2 * FRAMES] == T0  # it started over


def test_clock_follows_bag_time(session, token_bag):
    session.raw(bag.PLAN_TOKEN_TOPIC)
    clock = []
    session.client.node.create_subscription(
        Clock, '/clock', lambda m: clock.append(tokens.stamp_to_ns(m.clock)), 10)
    code, _, err = session.finish(session.cli('replay', str(token_bag), '--rate', '2',
                                              '--clock', '50', *WAIT))
    assert code == 0, err
    assert len(clock) > 10
    assert all(T0 <= c <= T0 + FRAMES * PERIOD_NS + 200_000_000 for c in clock)
    assert np.all(np.diff(clock) >= 0)


def test_start_paused_then_play_next_and_resume(session, token_bag):
    plan = session.raw(bag.PLAN_TOKEN_TOPIC)
    session.cli('replay', str(token_bag), '--rate', '5', '--start-paused', *WAIT)

    def call(name):
        client = session.client.node.create_client(Trigger, f'/riskmonitor_replay/{name}')
        assert client.wait_for_service(timeout_sec=20)
        future = client.call_async(Trigger.Request())
        assert session.client.spin_until(future.done, 10)
        return future.result()
    session.client.spin_for(1.0)
    assert not plan  # paused from the start
    # A frame is written plan token, motion tokens, collision loss: one message a step.
    assert call('play_next').success
    assert session.client.spin_until(lambda: len(plan) == 1, 5)
    assert call('play_next').success
    assert call('play_next').success
    session.client.spin_for(0.5)
    assert len(plan) == 1
    assert call('play_next').success
    assert session.client.spin_until(lambda: len(plan) == 2, 5)
    assert call('resume').success
    assert session.client.spin_until(lambda: len(plan) == FRAMES, 20)


def test_truncated_bag_plays_what_is_readable_and_says_what_was_lost(session, tmp_path):
    path = _write_bag(tmp_path / 'cut', frames=60, chunk_size=4096)
    (path / 'metadata.yaml').unlink()
    mcap_file = path / 'cut_0.mcap'
    mcap_file.write_bytes(mcap_file.read_bytes()[:mcap_file.stat().st_size * 2 // 3])
    plan = session.raw(bag.PLAN_TOKEN_TOPIC)
    code, out, err = session.finish(session.cli('replay', str(path), '--rate', '20',
                                                *WAIT))
    assert code == 0, err
    assert 'truncated' in err and 'lost' in err
    session.client.spin_for(0.3)
    assert 10 < len(plan) < 60


def _mcap_bytes(directory):
    return sum(p.stat().st_size for p in directory.glob('*.mcap'))


def _record(session, out, *extra):
    proc = session.cli('record', '--out', str(out), '--n-modes', str(N_MODES), *extra)
    # Give discovery a moment; the recorder subscribes to topics as they appear.
    session.client.spin_for(1.0)
    return proc


def test_record_a_replay_and_compare_frame_by_frame(session, token_bag, tmp_path):
    out = tmp_path / 'recorded'
    recorder = _record(session, out)
    code, _, err = session.finish(session.cli('replay', str(token_bag), '--rate', '4',
                                              *WAIT))
    assert code == 0, err
    session.client.spin_for(1.0)
    recorder.send_signal(signal.SIGINT)
    code, stdout, err = session.finish(recorder)
    assert code == 0, err
    assert (out / 'metadata.yaml').is_file()
    info = bag.read_info(out)
    assert info.custom_data['riskmonitor.n_modes'] == str(N_MODES)
    original = list(bag.iter_frames(token_bag))
    copy = list(bag.iter_frames(out))
    assert [f.stamp_ns for f in copy] == [f.stamp_ns for f in original]
    for a, b in zip(original, copy):
        for topic, array in a.tensors.items():
            np.testing.assert_array_equal(b.tensors[topic], array)
    assert bag.dump_qos([{'reliability': 'reliable'}]) != ''
    assert 'reliable' in info.qos_profiles[bag.PLAN_TOKEN_TOPIC]


@pytest.mark.parametrize('sig', [signal.SIGTERM, signal.SIGKILL])
def test_recording_survives_sigterm_and_a_hard_kill_leaves_readable_chunks(session, tmp_path,
                                                                           sig):
    source = _write_bag(tmp_path / 'long', frames=200)
    out = tmp_path / 'recorded'
    recorder = _record(session, out, '--chunk-size', '4096')
    player = session.cli('replay', str(source), '--rate', '2', *WAIT)
    assert session.client.spin_until(lambda: player.poll() is not None, 5) is False
    # Part of the way through: a quarter of the source's bytes recorded (a wait in seconds
    # counts the recorder's start-up too, which on a slow CPU took most of 4 s).
    quarter = _mcap_bytes(source) // 4
    assert session.client.spin_until(lambda: _mcap_bytes(out) > quarter, 60)
    recorder.send_signal(sig)
    code, _, err = session.finish(recorder)
    if sig == signal.SIGTERM:
        assert code == 0, err
        assert (out / 'metadata.yaml').is_file()
        frames = list(bag.iter_frames(out))  # complete and indexed: no truncation allowed
    else:
        assert code == -signal.SIGKILL
        assert not (out / 'metadata.yaml').exists()
        with pytest.raises(bag.BagError, match='truncated'):
            list(bag.iter_frames(out))
        report = bag.ReadReport()
        frames = list(bag.iter_frames(out, allow_truncated=True, report=report))
        assert report.truncated
        assert bag.read_info(out, allow_truncated=True).custom_data[
            'riskmonitor.n_modes'] == str(N_MODES)
    assert 5 < len(frames) < 200
    stamps = [f.stamp_ns for f in frames]
    assert stamps == sorted(stamps) and stamps[0] >= T0
