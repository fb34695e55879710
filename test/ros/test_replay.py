"""`riskmonitor replay` in its own process over real Fast DDS: what README and --help promise."""
import subprocess
import sys
import time

from cli_session import FRAMES, PERIOD_NS, stamp_of, T0, TOKEN_TOPICS, WAIT, write_bag
import numpy as np
import pytest
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from ros_harness import D, next_domain_id, ros_env
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Image
import yaml

from riskmonitor_ros import bag, tokens


def _offers(session, topic):
    return [p.qos_profile for p in session.client.node.get_publishers_info_by_topic(topic)
            if p.node_name == 'riskmonitor_replay']


def test_qos_overrides_file_sets_the_qos_each_topic_is_published_with(session, token_bag,
                                                                      tmp_path):
    overrides = tmp_path / 'qos.yaml'
    overrides.write_text(yaml.safe_dump({
        bag.PLAN_TOKEN_TOPIC: {'durability': 'transient_local', 'depth': 3},
        bag.MOTION_TOKENS_TOPIC: {'reliability': 'best_effort'}}))
    motion = session.raw(bag.MOTION_TOKENS_TOPIC, qos=QoSProfile(
        depth=100, reliability=ReliabilityPolicy.BEST_EFFORT))
    loss = session.raw(bag.COLLISION_LOSS_TOPIC)
    player = session.cli('replay', str(token_bag), '--start-paused',
                         '--qos-profile-overrides-path', str(overrides),
                         '--wait-for', bag.MOTION_TOKENS_TOPIC, bag.COLLISION_LOSS_TOPIC,
                         '--delay', '0')
    assert session.client.spin_until(lambda: all(_offers(session, t) for t in TOKEN_TOPICS), 30)
    plan_offer, motion_offer, loss_offer = (_offers(session, t)[0] for t in TOKEN_TOPICS)
    assert (plan_offer.reliability, plan_offer.durability) == (
        ReliabilityPolicy.RELIABLE, DurabilityPolicy.TRANSIENT_LOCAL)  # reliable: recorded
    assert (motion_offer.reliability, motion_offer.durability) == (
        ReliabilityPolicy.BEST_EFFORT, DurabilityPolicy.VOLATILE)
    assert (loss_offer.reliability, loss_offer.durability) == (  # no override: as recorded
        ReliabilityPolicy.RELIABLE, DurabilityPolicy.VOLATILE)
    # Depth is not visible over discovery; a late transient-local subscriber sees it: step six
    # frames (three messages each) out with no one on the plan topic, then join.
    for _ in range(6 * 3):
        assert session.call('play_next').success
    assert session.client.spin_until(lambda: len(loss) == 6, 10)
    assert len(motion) == 6
    late = session.raw(bag.PLAN_TOKEN_TOPIC, qos=QoSProfile(
        depth=100, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    assert session.client.spin_until(lambda: len(late) >= 3, 10)
    session.client.spin_for(0.5)  # and no more come
    assert [stamp_of(d) for _, d in late] == [T0 + i * PERIOD_NS for i in (3, 4, 5)]
    player.terminate()
    code, _, err = session.finish(player)
    assert code == 0, err


@pytest.mark.parametrize('content, says', [
    (None, 'no such QoS overrides file'),
    ('{/planner/plan_token: [', 'not YAML at line'),
    ('/planner/plan_token: {reliability: sometimes}',
     "reliability must be one of reliable, best_effort, got 'sometimes'"),
    ('/planner/plan_token: {depth: -1}', 'depth must be a positive integer'),
    ('/planner/plan_token: {deadline: 5}', "unknown QoS policy 'deadline'"),
], ids=['missing', 'bad_yaml', 'unknown_value', 'bad_depth', 'unknown_policy'])
def test_bad_qos_overrides_file_is_one_line_and_exit_1(token_bag, tmp_path, content, says):
    path = tmp_path / 'qos.yaml'
    if content is not None:
        path.write_text(content)
    result = subprocess.run(
        [sys.executable, '-m', 'riskmonitor_ros.cli.main', 'replay', str(token_bag), '--quiet',
         '--delay', '0', '--qos-profile-overrides-path', str(path)],
        env=ros_env(next_domain_id()), capture_output=True, text=True, timeout=120)
    assert result.returncode == 1, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and 'Traceback' not in result.stderr, result.stderr
    assert lines[0].startswith(f'riskmonitor replay: error: {path}: '), lines[0]
    assert says in lines[0]
    assert result.stdout == ''  # nothing was played


def test_exclude_regex_leaves_out_the_topics_it_matches(session, token_bag):
    plan, motion, loss = (session.raw(t) for t in TOKEN_TOPICS)
    code, out, err = session.finish(session.cli('replay', str(token_bag), '--rate', '10',
                                                '--exclude-regex', 'motion|coll', *WAIT))
    assert code == 0, err
    assert f'published {FRAMES} messages on 1 topics' in out
    assert session.client.spin_until(lambda: len(plan) == FRAMES, 5)
    assert not motion and not loss


def test_stamp_timing_spaces_messages_by_header_stamp_not_log_time(session, tmp_path):
    short_s, long_s = 0.1, 0.3
    gaps_ns = [int(short_s * 1e9), int(long_s * 1e9)] * 5
    stamps = [T0 + int(t) for t in np.cumsum([0, *gaps_ns])]
    log_times = [T0 + i * 200_000_000 for i in range(len(stamps))]  # evenly spaced: 0.2 s
    path = write_bag(tmp_path / 'stamped', stamps=stamps, log_times=log_times)
    plan = session.raw(bag.PLAN_TOKEN_TOPIC)
    code, _, err = session.finish(session.cli('replay', str(path), '--timing', 'stamp', *WAIT))
    assert code == 0, err
    assert session.client.spin_until(lambda: len(plan) == len(stamps), 5)
    assert [stamp_of(d) for _, d in plan] == stamps
    gaps = np.diff([t for t, _ in plan])
    assert np.median(gaps[0::2]) == pytest.approx(short_s, rel=0.3)  # log time: 0.2 s each
    assert np.median(gaps[1::2]) == pytest.approx(long_s, rel=0.3)


def test_bags_play_one_after_another_in_the_order_given(session, tmp_path):
    hour_ns = 3600 * 10**9
    # In neither name nor time order; an hour apart: one timeline over all would wait it out.
    bags = [write_bag(tmp_path / name, stamps=[start + i * PERIOD_NS for i in range(frames)])
            for name, start, frames in (('x', T0 + hour_ns, 5), ('a', T0, 7),
                                        ('m', T0 + 2 * hour_ns, 3))]
    plan, motion, loss = (session.raw(t) for t in TOKEN_TOPICS)
    code, out, err = session.finish(session.cli('replay', *map(str, bags), '--rate', '5',
                                                *WAIT))
    assert code == 0, err
    assert 'published 45 messages on 3 topics' in out
    assert session.client.spin_until(lambda: len(plan) == len(motion) == len(loss) == 15, 5)
    for topic, box in zip(TOKEN_TOPICS, (plan, motion, loss)):
        expected = [m.data for path in bags for m in bag.iter_raw(path, topic)]
        assert [d for _, d in box] == expected, topic


def test_pause_resume_toggle_and_play_next_services(session, tmp_path):
    path = write_bag(tmp_path / 'long', frames=40)  # 4 s at rate 1
    boxes = [session.raw(t) for t in TOKEN_TOPICS]

    def received():
        return sum(map(len, boxes))

    def held_still(seconds=0.7):
        session.client.spin_for(0.3)  # what was in flight when the call returned
        before = received()
        session.client.spin_for(seconds)
        return received() == before

    player = session.cli('replay', str(path), *WAIT)
    assert session.client.spin_until(lambda: received() >= 9, 30)
    assert session.call('pause').message == 'paused'
    assert held_still()
    n = received()
    reply = session.call('play_next')
    assert reply.success and reply.message == 'published the next message'
    assert session.client.spin_until(lambda: received() == n + 1, 5)
    assert held_still() and received() == n + 1  # one message a step
    assert session.call('toggle_paused').message == 'playing'
    assert session.client.spin_until(lambda: received() >= n + 7, 10)
    assert session.call('toggle_paused').message == 'paused'
    assert held_still()
    plan = boxes[0]
    left = FRAMES * 2 - len(plan)
    assert session.call('resume').message == 'playing'
    resumed = time.monotonic()
    reply = session.call('play_next')
    assert not reply.success and reply.message == 'not paused'
    code, _, err = session.finish(player)
    assert code == 0, err
    assert session.client.spin_until(lambda: received() == 3 * 2 * FRAMES, 5)
    assert [stamp_of(d) for _, d in plan] == [T0 + i * PERIOD_NS for i in range(2 * FRAMES)]
    # The pauses took no bag time: the rest plays at the bag's pace, not in a burst.
    assert plan[-1][0] - resumed > 0.7 * (left - 1) * PERIOD_NS * 1e-9


def test_clock_drives_a_node_on_use_sim_time(session, token_bag):
    node = session.client.node
    node.set_parameters([Parameter('use_sim_time', Parameter.Type.BOOL, True)])
    seen = []  # (the node's clock on arrival, the message's stamp), ns
    node.create_subscription(Image, bag.PLAN_TOKEN_TOPIC, lambda m: seen.append(
        (node.get_clock().now().nanoseconds, tokens.stamp_to_ns(m.header.stamp))), 100)
    code, _, err = session.finish(session.cli('replay', str(token_bag), '--clock', '100',
                                              *WAIT))
    assert code == 0, err
    assert session.client.spin_until(lambda: len(seen) == FRAMES, 5)
    assert node.get_clock().ros_time_is_active
    lag_s = np.array([now - stamp for now, stamp in seen]) * 1e-9
    # Bag time, not wall time (T0 is in 2023): each frame arrives at its stamp's time.
    assert np.all(np.abs(lag_s) < 0.2), lag_s


def _frames_with_extra(path, start_ns, extra_topic, extra_times, extra_first):
    """Write FRAMES plan tokens from start_ns, with 1x1 messages on extra_topic before or after."""
    with bag.BagWriter(path) as writer:
        def extra():
            for t in extra_times:
                writer.write_array(extra_topic, [[0.0]], int(t))
        if extra_first:
            extra()
        for i in range(FRAMES):
            writer.write_array(bag.PLAN_TOKEN_TOPIC, np.zeros((1, D)), start_ns + i * PERIOD_NS)
        if not extra_first:
            extra()
    return path


def test_clock_never_goes_back_over_a_pause_a_resume_and_the_end_of_a_bag(session, tmp_path):
    # Bag a ends with 10k messages not played: reading them takes a while, and bag time goes
    # on. Bag b, 10 s later, starts with as many. Bag a is paused once on the way.
    a_end = T0 + (FRAMES - 1) * PERIOD_NS
    b_start = T0 + 10 * 10**9
    a = _frames_with_extra(tmp_path / 'a', T0, '/tail', a_end + np.arange(1, 10_001), False)
    b = _frames_with_extra(tmp_path / 'b', b_start, '/head', b_start - np.arange(10_000, 0, -1),
                           True)
    plan = session.raw(bag.PLAN_TOKEN_TOPIC)
    clock = []  # (arrival, bag time ns)
    session.client.node.create_subscription(Clock, '/clock', lambda m: clock.append(
        (time.monotonic(), tokens.stamp_to_ns(m.clock))), 1000)
    player = session.cli('replay', str(a), str(b), '--clock', '100', '--exclude', '/tail',
                         '/head', *WAIT)
    assert session.client.spin_until(lambda: len(plan) >= 5, 30)
    assert session.call('pause').success
    session.client.spin_for(0.3)
    paused_from = time.monotonic()
    session.client.spin_for(0.7)
    paused_until = time.monotonic()
    assert session.call('resume').success
    code, _, err = session.finish(player)
    assert code == 0, err
    assert len(plan) == 2 * FRAMES
    values = np.array([c for _, c in clock])
    steps = np.diff(values)
    assert np.all(steps >= 0), steps[steps < 0]
    held = {c for t, c in clock if paused_from <= t <= paused_until}
    assert len(held) == 1  # it holds while paused
    in_a = values[values < b_start]
    assert np.max(np.diff(in_a)) < 250_000_000  # 10 ms ticks: no jump over the pause
    assert in_a[-1] >= a_end  # it reached bag a's end and stayed
    assert values[-1] >= b_start
