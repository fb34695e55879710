"""The expert drivers on the real highway-env: IDM, and IDM that also yields."""
import numpy as np
import pytest
from highway_env.vehicle.behavior import IDMVehicle

from riskmonitor_bench.sim import scenarios
from riskmonitor_bench.sim.episode import run_episode
from riskmonitor_bench.sim.expert import expert_class, YieldingIDMVehicle
from riskmonitor_bench.sim.world import World

SIDE = scenarios.select('train', 'side')[0]  # a car crossing the ego path, timed to meet it
SIDE_SEED = 0  # a run in which the crossing car comes into conflict with the ego


def _accelerations(vehicle):
    """Return (the vehicle's own, highway-env's IDM) acceleration, as the vehicle's act() asks."""
    front, rear = vehicle.road.neighbour_vehicles(vehicle, vehicle.lane_index)
    return (vehicle.acceleration(vehicle, front, rear),
            IDMVehicle.acceleration(vehicle, vehicle, front, rear))


def _step_until_conflict(world, limit_s=5.0):
    while world.ego.conflict_time() is None:
        assert world.time < limit_s, 'the crossing car never came into conflict'
        world.step(0.1)  # the road's act() drives the expert ego


def test_expert_names():
    assert expert_class('idm') is IDMVehicle
    assert expert_class('yielding') is YieldingIDMVehicle
    with pytest.raises(ValueError, match='expert must be one of'):
        expert_class('human')
    assert isinstance(World(SIDE, 0, expert='yielding').ego, YieldingIDMVehicle)
    assert type(World(SIDE, 0, expert='idm').ego) is IDMVehicle


def test_yielding_expert_brakes_for_a_crossing_car_and_only_for_it():
    world = World(SIDE, SIDE_SEED, expert='yielding')
    ego = world.ego
    _step_until_conflict(world)
    own, idm = _accelerations(ego)
    assert own < idm - 1.0  # IDM alone does not see it
    world.road.vehicles.remove(world.actor)
    assert ego.conflict_time() is None
    own, idm = _accelerations(ego)
    assert own == pytest.approx(idm)


def test_yielding_expert_stops_but_never_reverses():
    world = World(SIDE, SIDE_SEED, expert='yielding')
    ego = world.ego
    world.actor.position = ego.position + 6.0 * ego.direction  # stopped across the ego's path
    world.actor.heading = ego.heading + np.pi / 2
    world.actor.speed = 0.0
    for speed in (0.0, 0.05):
        ego.speed = speed
        assert ego.conflict_time() is not None
        own, idm = _accelerations(ego)
        assert idm < -speed / 0.1  # IDM alone would drive it backwards
        assert own == pytest.approx(-speed / 0.1)  # it stops and holds


def test_yielding_expert_ignores_the_car_ahead_in_its_lane():
    """IDM already follows the vehicle ahead; the yielding rule does not brake for it twice."""
    scene = next(s for s in scenarios.select('train', 'stationary') if s.actor == 'vehicle')
    world = World(scene, 0, expert='yielding')
    ego = world.ego
    assert np.dot(world.actor.position - ego.position, ego.direction) > 0
    assert ego.conflict_time() is None
    own, idm = _accelerations(ego)
    assert own == pytest.approx(idm) and idm < 0  # IDM brakes for the stopped car; no more


def test_yielding_expert_gives_way_in_roundabouts_where_idm_crashes():
    """Seeds on which highway-env's IDM enters the roundabout into circulating traffic."""
    runs = [(scenarios.scene(name), seed) for name in ('roundabout-north', 'roundabout-east')
            for seed in (101, 102)]
    assert all(run_episode(scene, seed, expert='idm').collided for scene, seed in runs)
    yielding = [run_episode(scene, seed, expert='yielding') for scene, seed in runs]
    assert not any(r.collided for r in yielding)
    assert all(min(p[3] for p in r.ego_poses) >= 0.0 for r in yielding)  # it waited, forwards


def test_expert_runs_for_planner_training_follow_the_chosen_expert():
    from riskmonitor_bench.sim.train_planner import collect_expert

    scenes = ['roundabout-north']
    idm, _ = collect_expert(scenes, 1, seed=3, workers=1, progress=False, expert='idm')
    yielding, _ = collect_expert(scenes, 1, seed=3, workers=1, progress=False,
                                 expert='yielding')
    assert idm and yielding
    assert np.array_equal(idm[0]['ego'], yielding[0]['ego'])  # the same run's first frame
    targets = [np.concatenate([s['expert'] for s in r]) for r in (idm, yielding)]
    assert len(targets[0]) != len(targets[1]) or not np.allclose(*targets)


def test_planner_training_pipeline_records_and_uses_its_expert(tmp_path):
    from riskmonitor_bench.sim import pipeline
    from riskmonitor_bench.sim.planner import load_planner

    path = tmp_path / 'planner.safetensors'
    info = pipeline.train_default_planner(path, {'train': 1, 'val': 1}, seed=0, workers=1,
                                          epochs=1, progress=False, expert='yielding')
    n_train = len(scenarios.select('train', 'nominal'))
    assert info['expert_driver'] == 'yielding'
    assert info['expert']['train']['runs'] == n_train and info['expert']['train']['frames'] > 0
    assert info['expert']['val']['frames'] > 0
    assert load_planner(path)[1]['expert_driver'] == 'yielding'
