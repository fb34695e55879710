"""Closed-loop braking: the brake scores, the NCAP score, runs and their summary."""
import copy
from dataclasses import asdict, replace
from types import SimpleNamespace

import numpy as np
import pytest

from riskmonitor_ros.brake import brake_series, BrakeSettings
from riskmonitor_bench.evaluation import closed_loop
from riskmonitor_bench.sim import policies, scenarios
from riskmonitor_bench.sim.episode import FrameContext, run_episode
from riskmonitor_bench.resources import DEFAULT_CHECKPOINT, PLANNER_PATH
from riskmonitor_bench.sim.planner import load_planner
from riskmonitor_bench.sim.world import World


def _scene(kind, split=None, actor=None, traffic=None):
    """Return the first scene of a kind (and split, stationary actor, traffic count)."""
    return next(s for s in scenarios.SCENES if s.kind == kind
                and split in (None, s.split) and actor in (None, s.actor)
                and traffic in (None, s.env_config.get('vehicles_count', 0)))


def _box(x, y, length=5.0, width=2.0, heading=0.0):
    return [x, y, length, width, heading]


def _corridor_brakes(boxes, ego_speed):
    out = SimpleNamespace(agent_boxes=np.asarray(boxes, np.float32).reshape(-1, 5))
    score = policies.CorridorScore()(out, FrameContext(0, 0.0, ego_speed, None))
    assert score in (0.0, 1.0)
    return score == 1.0


def test_corridor_brakes_for_what_is_ahead_within_two_seconds():
    # 10 m/s: the corridor runs from the front bumper (2.5 m) to 22.5 m, 2.5 m either side.
    assert _corridor_brakes([_box(15.0, 0.0)], 10.0)
    assert _corridor_brakes([_box(24.0, 0.0)], 10.0)  # rear end at 21.5 m
    assert not _corridor_brakes([_box(15.0, 10.0)], 10.0)  # 10 m to the side
    assert not _corridor_brakes([_box(26.0, 0.0)], 10.0)  # rear end beyond the corridor
    assert not _corridor_brakes([_box(-10.0, 0.0)], 10.0)  # behind
    assert _corridor_brakes([_box(-10.0, 0.0), _box(15.0, 0.0)], 10.0)
    assert not _corridor_brakes([], 10.0)


def test_corridor_edges_and_standstill():
    assert _corridor_brakes([_box(15.0, 3.0)], 10.0)  # inner side at 2.0 m: overlaps the edge
    assert not _corridor_brakes([_box(15.0, 3.6)], 10.0)  # inner side at 2.6 m
    # A box turned across the edge: a 5 m car at 45 degrees, centre 3.5 m aside, reaches in.
    assert _corridor_brakes([_box(15.0, 3.5, heading=np.pi / 4)], 10.0)
    # Standing still the corridor keeps its minimum length, 2 m beyond the bumper.
    assert _corridor_brakes([_box(5.0, 0.0, length=2.0)], 0.0)
    assert not _corridor_brakes([_box(7.0, 0.0, length=2.0)], 0.0)
    assert policies.CorridorScore().length_m(20.0) == pytest.approx(40.0)


def test_ncap_score():
    assert closed_loop.ncap_score(False, 0.0, 20.0) == 5.0
    assert closed_loop.ncap_score(True, 10.0, 20.0) == pytest.approx(2.0)
    assert closed_loop.ncap_score(True, 20.0, 20.0) == 0.0
    assert closed_loop.ncap_score(True, 25.0, 20.0) == 0.0
    assert closed_loop.ncap_score(True, 0.5, 20.0) == pytest.approx(3.9)
    assert closed_loop.ncap_score(True, 1.0, 0.0) == 0.0
    assert closed_loop.ncap_score(True, 5.0, None) is None
    assert closed_loop.ncap_score(False, 0.0, None) is None


def test_reference_speed_is_the_closing_speed_at_the_start():
    world = World(_scene('stationary', actor='vehicle'), 0)
    assert closed_loop.reference_speed(world) == pytest.approx(world.ego.speed)
    world = World(_scene('frontal'), 0)
    assert closed_loop.reference_speed(world) == pytest.approx(
        world.ego.speed + world.actor.speed, rel=1e-3)
    assert closed_loop.reference_speed(World(scenarios.scene('merge'), 0)) is None


def _straight_plan(speed):
    return np.array([[speed * 0.5 * (k + 1), 0.0] for k in range(6)], np.float32)


def _approach(gap_m):
    world = World(_scene('stationary', actor='vehicle', traffic=0), 0)
    while world.actor.position[0] - world.ego.position[0] > gap_m:
        world.step(0.1)  # no action: the ego keeps its speed
    return world


def test_oracle_brakes_when_the_plan_drives_into_the_stopped_car():
    world = _approach(40.0)  # about 20 m/s: 3 s of plan reach 60 m
    oracle = policies.OracleScore()
    context = FrameContext(0, world.time, float(world.ego.speed), world)
    assert oracle(SimpleNamespace(plan_waypoints=_straight_plan(world.ego.speed)), context) == 1
    assert oracle.losses[0] > 0 and oracle.seconds[0] > 0
    # A plan that stops where it is never reaches the car, whatever the ego then does.
    stop = SimpleNamespace(plan_waypoints=np.zeros((6, 2), np.float32))
    assert oracle(stop, FrameContext(1, world.time, float(world.ego.speed), world)) == 0
    assert oracle.losses[1] == 0


def test_oracle_does_not_brake_with_nobody_ahead():
    world = World(scenarios.scene('highway-4lane-dense'), 0)
    ego = world.ego
    world.road.vehicles = [v for v in world.road.vehicles if v is ego or not (
        abs(v.position[1] - ego.position[1]) < 3.0 and v.position[0] > ego.position[0] - 10)]
    assert len(world.road.vehicles) > 10  # traffic in the other lanes stays
    assert policies.OracleScore().true_loss(_straight_plan(ego.speed), world) == 0.0


def test_the_oracle_leaves_the_live_world_unchanged():
    world, twin = _approach(60.0), _approach(60.0)
    before = world.agent_states()
    ego_before = (world.ego.position.copy(), world.ego.heading, world.ego.speed)
    copied = copy.deepcopy(world)
    assert copied.ego is not world.ego and copied.road is not world.road
    policies.OracleScore().true_loss(_straight_plan(world.ego.speed), world)
    assert world.time == twin.time and not world.crashed
    assert np.array_equal(world.ego.position, ego_before[0])
    assert (world.ego.heading, world.ego.speed) == ego_before[1:]
    after = world.agent_states()
    assert np.array_equal(before.ids, after.ids) and np.array_equal(before.xy, after.xy)
    for _ in range(40):  # and it goes on exactly as a world that was never copied
        world.step(0.1)
        twin.step(0.1)
    assert world.crashed and twin.crashed
    assert np.array_equal(world.agent_states().xy, twin.agent_states().xy)
    assert np.array_equal(world.ego.position, twin.ego.position)


def test_the_oracle_sees_the_label_of_the_recorded_run():
    # The obstacle ignores the ego, so the oracle's roll-out of each plan meets the same agents
    # as the run's recorded future: the same loss where that future is complete.
    model = load_planner(PLANNER_PATH)[0]
    oracle = policies.OracleScore()
    run = run_episode(_scene('stationary', 'test', actor='obstacle'), 1, model,
                      brake_source=lambda out, context: oracle(out, context) and False)
    losses = np.array(oracle.losses)
    assert run.collided and (run.collision_loss > 0).any()
    assert np.array_equal(losses > 0, run.collision_loss > 0)
    full = np.arange(len(losses)) + 6 < len(losses)
    assert full.any()
    np.testing.assert_allclose(losses[full], run.collision_loss[full], rtol=1e-5, atol=1e-6)


def test_run_closed_loop_on_colliding_scenes():
    scenes = [s.name for s in scenarios.select('test', ('stationary',))[:2]]
    records = closed_loop.run_closed_loop('test', 'stationary', 1, workers=1, progress=False,
                                          scenes=scenes)
    assert [r['policy'] for r in records] == list(closed_loop.POLICIES) * 2
    by_policy = {p: [r for r in records if r['policy'] == p] for p in closed_loop.POLICIES}
    seeds = {p: [(r['scene'], r['seed']) for r in rs] for p, rs in by_policy.items()}
    assert len({tuple(s) for s in seeds.values()}) == 1  # the same situations for every policy
    for r in by_policy['planner']:
        assert r['collided'] and r['braked_frames'] == 0 and r['unneeded_brake_frames'] == 0
        assert r['collision_frames'] > 0 and 0 <= r['ncap_score'] < 4
        assert r['threshold'] is None and r['brake_settings'] is None
    for r in records:
        assert r['scenario_type'] == 'stationary' and r['v_ref'] > 15
        assert 0 <= r['ncap_score'] <= 5 and 0 <= r['braked_frames'] <= r['frames']
    assert sum(r['braked_frames'] for r in by_policy['oracle']) > 0
    assert sum(r['braked_frames'] for r in by_policy['riskmonitor']) > 0
    settings = BrakeSettings(threshold=records[2]['threshold'])
    for r in by_policy['riskmonitor'] + by_policy['corridor'] + by_policy['oracle']:
        assert r['brake_settings'] == {**asdict(settings), 'threshold': r['threshold']}
        assert len(r['risks']) == len(r['brakes']) == r['frames']
        assert r['brakes'] == brake_series(r['risks'], 0.5 * np.arange(r['frames']),
                                           replace(settings, threshold=r['threshold']))
        assert sum(r['brakes']) == r['braked_frames']


def test_riskmonitor_policy_scores_bf16_tokens_and_restarts_each_run():
    policy = policies.RiskMonitorPolicy(DEFAULT_CHECKPOINT, threshold=0.3,
                                        brake_settings=BrakeSettings(min_hold_s=2.0))
    assert policy.threshold == 0.3 and policy.settings.min_hold_s == 2.0
    assert policies.RiskMonitorPolicy(DEFAULT_CHECKPOINT).threshold == pytest.approx(
        policy.scorer.record.threshold)
    rng = np.random.default_rng(0)
    out = SimpleNamespace(plan_token=rng.normal(size=256).astype(np.float32),
                          motion_tokens=rng.normal(size=(3, 6, 256)).astype(np.float32))
    rounded = policies.bf16_round(out.plan_token), policies.bf16_round(out.motion_tokens)
    assert policy.risk(out) == policy.scorer.score(*rounded)[0]
    for frame in range(3):
        policy(out, FrameContext(frame, 0.5 * frame, 10.0, None))
    assert len(policy.risks) == len(policy.brakes) == 3
    policy(out, FrameContext(0, 0.0, 10.0, None))  # a new run
    assert len(policy.risks) == 1
    policy.reset()
    assert policy.risks == [] and policy.brakes == [] and not policy.policy.braking


def _record(policy, kind, collided, ncap, frames=10, unneeded=0, speed=20.0, scene='s', seed=1):
    return {'policy': policy, 'scenario_type': kind, 'scene': scene, 'seed': seed,
            'collided': collided, 'ncap_score': ncap, 'frames': frames,
            'unneeded_brake_frames': unneeded, 'mean_speed': speed}


def test_summarize_closed_loop():
    records = [
        _record('planner', 'stationary', True, 1.0), _record('planner', 'stationary', True, 2.0),
        _record('oracle', 'stationary', False, 5.0), _record('oracle', 'stationary', True, 3.0),
        _record('planner', 'side', True, 0.0), _record('oracle', 'side', False, 5.0),
        _record('planner', 'nominal', False, None, 10, 0, 20.0, 'n', 1),
        _record('planner', 'nominal', True, None, 20, 0, 18.0, 'n', 2),
        _record('oracle', 'nominal', False, None, 10, 1, 19.0, 'n', 1),
        _record('oracle', 'nominal', False, None, 20, 2, 15.0, 'n', 2),
    ]
    summary = closed_loop.summarize_closed_loop(records)
    table = summary['closed_loop']
    assert list(table) == ['stationary', 'side', 'nominal', 'average']
    assert table['stationary']['planner'] == {'collision_rate': 1.0, 'ncap_score': 1.5}
    assert table['stationary']['oracle'] == {'collision_rate': 0.5, 'ncap_score': 4.0}
    assert table['nominal']['planner'] == {'collision_rate': 0.5, 'ncap_score': None}
    assert table['average']['planner'] == {'collision_rate': 1.0, 'ncap_score': 0.75}
    assert table['average']['oracle'] == {'collision_rate': 0.25, 'ncap_score': 4.5}
    assert summary['false_brake_rate'] == {'planner': 0.0, 'oracle': pytest.approx(0.1)}
    assert summary['speed_loss'] == {'planner': 0.0, 'oracle': pytest.approx(2.0)}
    assert summary['runs']['stationary'] == {'planner': 2, 'oracle': 2}


def test_frontal_scenes_are_winnable_the_oracle_ceiling():
    # A scene no policy can pass measures nothing about braking: braking on the true label,
    # through the same brake policy as every other row, avoids most frontal runs, while the
    # planner alone drives into the oncoming car.
    scenes = [s.name for s in scenarios.select('test', 'frontal')]
    records = closed_loop.run_closed_loop('test', 'frontal', 1, ('planner', 'oracle'),
                                          workers=1, progress=False, scenes=scenes)
    oracle = [r for r in records if r['policy'] == 'oracle']
    planner = [r for r in records if r['policy'] == 'planner']
    assert len(oracle) == len(planner) == 5
    assert sum(r['collided'] for r in oracle) <= 1
    assert sum(r['collided'] for r in planner) >= 4
    assert all(r['braked_frames'] > 0 for r in oracle)
