"""Scenario table and scenario construction on the real highway-env."""
import numpy as np
import pytest

from riskmonitor_bench.sim import scenarios
from riskmonitor_bench.sim.perception import to_ego_frame
from riskmonitor_bench.sim.world import World


def _actor_in_ego_frame(world):
    xy, heading = to_ego_frame(world.actor.position[None], world.actor.heading,
                               world.ego.position, world.ego.heading)
    return xy[0], float(heading)


def test_splits_hold_disjoint_scenes_of_every_kind():
    names = [s.name for s in scenarios.SCENES]
    assert len(names) == len(set(names))
    for kind in scenarios.KINDS:
        for split in scenarios.SPLITS:
            assert scenarios.select(split, kind), (split, kind)
    assert scenarios.set_kinds('critical') == ('stationary', 'frontal', 'side')
    with pytest.raises(ValueError):
        scenarios.select('holdout', 'nominal')
    with pytest.raises(ValueError):
        scenarios.scene('no-such-scene')


def test_train_scenes_hold_every_intersection_manoeuvre_of_the_held_out_scenes():
    # The planner is trained on nominal train scenes only; a crossing it never saw in training
    # (straight on or right at the intersection) made it drive into crossing traffic. The
    # roundabout's exits differ between the splits (its share stayed at about 4 %).
    def turns(split):
        return {s.destination for s in scenarios.select(split, 'nominal')
                if s.env == 'intersection-v1'}

    assert turns('val') and turns('test')
    assert turns('val') | turns('test') <= turns('train')


@pytest.mark.parametrize('scene', scenarios.select('train', 'stationary')
                         + scenarios.select('test', 'stationary'), ids=lambda s: s.name)
def test_stationary_actor_stands_in_the_ego_lane_at_the_gap(scene):
    world = World(scene, seed=3)
    xy, _ = _actor_in_ego_frame(world)
    assert abs(xy[0] - scene.gap_m) < 4 * scene.jitter_start_m
    assert abs(xy[1]) < 1.5
    assert world.actor.speed == 0.0
    assert world.ego.speed == pytest.approx(scene.ego_speed, rel=0.3)


@pytest.mark.parametrize('scene', scenarios.select('test', 'frontal'), ids=lambda s: s.name)
def test_frontal_target_comes_towards_the_ego_in_its_lane(scene):
    world = World(scene, seed=4)
    xy, heading = _actor_in_ego_frame(world)
    assert abs(abs(heading) - np.pi) < 0.1  # oncoming
    assert abs(xy[1]) <= scene.jitter_lateral_m + 1e-9  # in the ego lane, NeuroNCAP's jitter
    closing = scene.ego_speed + scene.actor_speed
    assert abs(xy[0] / closing - scene.meet_s) < 1.5  # meets around meet_s
    assert world.actor.speed == scene.actor_speed
    while world.time < scene.duration_s and not world.crashed:
        world.ego.act({'acceleration': 0.0, 'steering': 0.0})
        world.step(0.1)
    assert world.crashed  # an ego that does not react collides within the run


def test_scene_rule_counts_and_disjoint_splits():
    counts = {(s.kind, s.split): 0 for s in scenarios.SCENES}
    for s in scenarios.SCENES:
        counts[s.kind, s.split] += 1
    # NeuroNCAP's 10 stationary, 5 frontal and 5 side scenarios; val half of test.
    assert [counts[k, 'test'] for k in scenarios.CRITICAL_KINDS] == [10, 5, 5]
    assert [counts[k, 'val'] for k in scenarios.CRITICAL_KINDS] == [5, 3, 3]
    assert counts['nominal', 'test'] >= 10 and counts['nominal', 'val'] >= 5
    # The rule is a pure function of its seed: the table is what it says.
    assert scenarios.critical_scenes() == scenarios.SCENES[:len(scenarios.critical_scenes())]
    # Disjoint: no two scenes share their settings (a scene is its settings, not its name).
    settings = [scenarios.settings_key(s) for s in scenarios.SCENES]
    assert len(settings) == len(set(settings))
    # Every frontal scene follows one of NeuroNCAP's files; the test ones use all five.
    files = {(speed, lon, lat) for _, speed, lon, lat in scenarios.NEURONCAP_FRONTAL}
    frontal = scenarios.select('test', 'frontal')
    assert {(s.actor_speed, s.jitter_start_m, s.jitter_lateral_m) for s in frontal} == files
    assert all(s.duration_s == 8.0 and s.jitter_uniform for s in frontal)


@pytest.mark.parametrize('scene', scenarios.select('train', 'side'), ids=lambda s: s.name)
def test_side_actor_crosses_the_ego_path(scene):
    world = World(scene, seed=5)
    xy, heading = _actor_in_ego_frame(world)
    assert abs(abs(heading) - np.pi / 2) < 0.2  # perpendicular to the ego
    assert xy[0] > 0
    assert np.sign(xy[1]) != 0
    while world.time < scene.duration_s and not world.crashed:
        world.ego.act({'acceleration': 0.0, 'steering': 0.0})
        world.step(0.1)
    assert world.crashed


@pytest.mark.parametrize('scene', scenarios.select('train', 'nominal'), ids=lambda s: s.name)
def test_nominal_scene_has_traffic_and_a_route(scene):
    world = World(scene, seed=6)
    states = world.agent_states()
    assert len(states.ids) >= 2
    assert len(set(states.ids.tolist())) == len(states.ids)
    points = world.route_points(10, 5.0)
    assert points.shape == (10, 2)
    steps = np.linalg.norm(np.diff(points, axis=0), axis=1)
    # highway-env's roundabout entry ends a few metres off the ring lane it joins.
    assert np.all(steps < 11.0) and np.median(steps) == pytest.approx(5.0, abs=0.2)


def test_runs_are_jittered_and_seeded():
    scene = scenarios.select('train', 'stationary')[0]
    a, b, c = World(scene, 1), World(scene, 1), World(scene, 2)
    assert np.allclose(a.actor.position, b.actor.position) and a.ego.speed == b.ego.speed
    assert not np.allclose(a.actor.position, c.actor.position)
