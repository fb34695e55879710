"""`riskmonitor replay` and `riskmonitor record` as separate processes over real Fast DDS."""
import signal

from cli_session import FRAMES, PERIOD_NS, stamp_of, T0, TOKEN_TOPICS, WAIT, WAIT_ALL, write_bag
import numpy as np
import pytest
from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, LivelinessPolicy, QoSProfile, ReliabilityPolicy
from ros_harness import N_MODES
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Image
import yaml

from riskmonitor_ros import bag, tokens
from riskmonitor_ros.record import offered_qos


def test_replay_publishes_the_recorded_bytes_with_the_recorded_timing(session, token_bag):
    plan = session.raw(bag.PLAN_TOKEN_TOPIC)
    motion = session.raw(bag.MOTION_TOKENS_TOPIC)
    code, out, err = session.finish(session.cli('replay', str(token_bag), '--rate', '2',
                                                *WAIT))
    assert code == 0, err
    assert f'published {3 * FRAMES} messages' in out
    assert session.client.spin_until(lambda: len(plan) == len(motion) == FRAMES, 5)
    recorded = {t: [m.data for m in bag.iter_raw(token_bag, t)] for t in
                (bag.PLAN_TOKEN_TOPIC, bag.MOTION_TOKENS_TOPIC)}
    assert [d for _, d in plan] == recorded[bag.PLAN_TOKEN_TOPIC]  # byte for byte
    assert [d for _, d in motion] == recorded[bag.MOTION_TOKENS_TOPIC]
    gaps = np.diff([t for t, _ in plan])
    assert np.median(gaps) == pytest.approx(0.05, rel=0.3)  # 0.1 s at rate 2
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
    assert session.client.spin_until(lambda: len(plan) == len(motion) == 8, 5)
    stamps = [stamp_of(d) for _, d in plan]
    # Bag time 0.5 s to 1.25 s: frames 5 .. 12.
    assert stamps == [T0 + i * PERIOD_NS for i in range(5, 13)]
    assert len(motion) == 8 and not loss
    only = session.raw(bag.PLAN_TOKEN_TOPIC)
    code, _, err = session.finish(session.cli('replay', str(token_bag), '--rate', '10',
                                              '--topics', bag.PLAN_TOKEN_TOPIC, *WAIT))
    assert code == 0, err
    assert session.client.spin_until(lambda: len(only) == FRAMES, 5)
    assert len(motion) == 8


def test_loop_plays_again_until_stopped(session, token_bag):
    plan = session.raw(bag.PLAN_TOKEN_TOPIC)
    proc = session.cli('replay', str(token_bag), '--rate', '10', '--loop',
                       *WAIT)
    assert session.client.spin_until(lambda: len(plan) >= 2 * FRAMES + 3, 30)
    proc.send_signal(signal.SIGINT)
    code, out, _ = session.finish(proc)
    assert code == 0 and 'loops' in out
    stamps = [stamp_of(d) for _, d in plan]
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
    plan, motion, loss = (session.raw(t) for t in TOKEN_TOPICS)
    session.cli('replay', str(token_bag), '--rate', '5', '--start-paused', *WAIT)
    call = session.call
    assert call('pause').success  # the services are up, the player waits
    session.client.spin_for(1.0)
    assert not plan  # paused from the start
    # A frame is written plan token, motion tokens, collision loss: one message a step.
    assert call('play_next').success
    assert session.client.spin_until(lambda: len(plan) == 1, 5)
    assert call('play_next').success
    assert call('play_next').success
    assert session.client.spin_until(lambda: len(motion) == len(loss) == 1, 5)
    assert len(plan) == 1
    assert call('play_next').success
    assert session.client.spin_until(lambda: len(plan) == 2, 5)
    assert call('resume').success
    assert session.client.spin_until(lambda: len(plan) == FRAMES, 20)


def test_truncated_bag_plays_what_is_readable_and_says_what_was_lost(session, tmp_path):
    path = write_bag(tmp_path / 'cut', frames=60, chunk_size=4096)
    (path / 'metadata.yaml').unlink()
    mcap_file = path / 'cut_0.mcap'
    mcap_file.write_bytes(mcap_file.read_bytes()[:mcap_file.stat().st_size * 2 // 3])
    plan = session.raw(bag.PLAN_TOKEN_TOPIC)
    code, out, err = session.finish(session.cli('replay', str(path), '--rate', '20',
                                                *WAIT))
    assert code == 0, err
    assert 'truncated' in err and 'lost' in err
    published = int(out.split()[1]) // 3  # 'published N messages ...', whole frames
    assert 10 < published < 60
    assert session.client.spin_until(lambda: len(plan) >= published, 5)


def _mcap_bytes(directory):
    return sum(p.stat().st_size for p in directory.glob('*.mcap'))


def _record(session, out, *extra):
    # The recorder subscribes to topics as they appear; a replay with WAIT_ALL plays only once
    # it has subscribed to each.
    return session.cli('record', '--out', str(out), '--n-modes', str(N_MODES), *extra)


def test_record_a_replay_and_compare_frame_by_frame(session, token_bag, tmp_path):
    out = tmp_path / 'recorded'
    recorder = _record(session, out)
    code, _, err = session.finish(session.cli('replay', str(token_bag), '--rate', '4',
                                              *WAIT_ALL))
    assert code == 0, err
    assert 'acknowledged' not in err  # the recorder had every message when the replay ended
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


@pytest.mark.parametrize('sig', [signal.SIGTERM, signal.SIGKILL])
def test_recording_survives_sigterm_and_a_hard_kill_leaves_readable_chunks(session, tmp_path,
                                                                           sig):
    source = write_bag(tmp_path / 'long', frames=200)
    out = tmp_path / 'recorded'
    recorder = _record(session, out, '--chunk-size', '4096')
    player = session.cli('replay', str(source), '--rate', '2', *WAIT_ALL)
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


def test_recorded_qos_is_the_publishers_offer_and_plays_back_with_it(session, tmp_path):
    out = tmp_path / 'recorded'
    offer = QoSProfile(depth=3, reliability=ReliabilityPolicy.BEST_EFFORT,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL,
                       deadline=Duration(seconds=2), lifespan=Duration(seconds=5),
                       liveliness=LivelinessPolicy.MANUAL_BY_TOPIC,
                       liveliness_lease_duration=Duration(seconds=3))
    pub = session.client.node.create_publisher(Image, '/probe', offer)
    recorder = _record(session, out, '/probe', '--chunk-size', '4096')
    assert session.client.spin_until(lambda: pub.get_subscription_count() > 0, 30)
    big = np.zeros((1, 2048), np.float32)  # 8 KB: every message closes a 4 KB chunk

    def recorded_some():
        pub.publish(tokens.array_to_image(big, T0))
        return _mcap_bytes(out) > 32 * 1024
    assert session.client.spin_until(recorded_some, 30)  # best effort: some, not all
    recorder.send_signal(signal.SIGINT)
    code, _, err = session.finish(recorder)
    assert code == 0, err
    recorded = yaml.safe_load(bag.read_info(out).qos_profiles['/probe'])
    # What the publisher offers, policy by policy, as DDS discovery tells it. Discovery does not
    # carry history and depth (they are the writer's own business): rosbag2 records those as
    # `unknown`, 0, and so do we.
    assert recorded == [{**offered_qos(offer), 'history': 'unknown', 'depth': 0}]
    assert recorded[0]['reliability'] == 'best_effort'
    assert recorded[0]['durability'] == 'transient_local'
    assert recorded[0]['liveliness'] == 'manual_by_topic'
    assert recorded[0]['deadline'] == {'sec': 2, 'nsec': 0}
    # Played back, the topic is offered with the recorded policies (and a real depth).
    session.client.node.destroy_publisher(pub)
    player = session.cli('replay', str(out), '--start-paused', '--delay', '0')

    def offered():
        return [p.qos_profile for p in session.client.node.get_publishers_info_by_topic(
            '/probe') if p.node_name == 'riskmonitor_replay']
    assert session.client.spin_until(offered, 30)
    assert offered()[0].reliability == ReliabilityPolicy.BEST_EFFORT
    assert offered()[0].durability == DurabilityPolicy.TRANSIENT_LOCAL
    player.send_signal(signal.SIGINT)
    code, _, err = session.finish(player)
    assert code == 0, err
    assert 'depth' not in err, err  # no "zero depth with KEEP_LAST" from rclpy
