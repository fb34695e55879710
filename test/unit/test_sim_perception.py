"""Perception-error model: noise statistics, misses, false detections and latency."""
import numpy as np
import pytest

from riskmonitor_bench.sim.perception import perceive, PerceptionConfig, to_ego_frame
from riskmonitor_bench.sim.world import AgentStates

CLEAN = dict(position_noise_m=0.0, position_noise_per_m=0.0, heading_noise_rad=0.0,
             speed_noise_mps=0.0, size_noise_m=0.0, miss_prob_near=0.0, miss_prob_far=0.0,
             false_per_frame=0.0, latency_s=0.0)


def _states(xy, speed=0.0, heading=0.0):
    n = len(xy)
    return AgentStates(np.arange(n), np.asarray(xy, float), np.full(n, heading),
                       np.full(n, speed), np.tile([5.0, 2.0], (n, 1)))


def test_ego_frame_rotates_and_translates():
    xy, heading = to_ego_frame(np.array([[10.0, 5.0]]), np.pi / 2, np.array([10.0, 0.0]),
                               np.pi / 2)
    assert xy[0] == pytest.approx([5.0, 0.0])
    assert heading == pytest.approx(0.0)


def test_without_errors_perception_is_the_truth_in_the_ego_frame():
    cfg = PerceptionConfig(**CLEAN)
    states = _states([[30.0, 2.0], [-10.0, -3.0], [500.0, 0.0]])
    scene = perceive(states, np.zeros(2), 0.0, 10.0, np.random.default_rng(0), cfg)
    assert scene.source.tolist() == [1, 0]  # nearest first; the far agent is out of range
    assert scene.boxes[1, :2] == pytest.approx([30.0, 2.0])
    assert scene.boxes[:, 2:4] == pytest.approx(np.tile([5.0, 2.0], (2, 1)))


def test_position_noise_grows_with_distance():
    cfg = PerceptionConfig(**{**CLEAN, 'position_noise_m': 0.2, 'position_noise_per_m': 0.01})
    rng = np.random.default_rng(1)
    errors = {10.0: [], 60.0: []}
    for _ in range(2000):
        for x in errors:
            scene = perceive(_states([[x, 0.0]]), np.zeros(2), 0.0, 0.0, rng, cfg)
            errors[x].append(scene.boxes[0, 0] - x)
    assert np.std(errors[10.0]) == pytest.approx(0.3, rel=0.1)
    assert np.std(errors[60.0]) == pytest.approx(0.8, rel=0.1)
    assert abs(np.mean(errors[60.0])) < 0.05


def test_miss_rate_rises_with_distance_and_false_detections_are_poisson():
    cfg = PerceptionConfig(**{**CLEAN, 'miss_prob_near': 0.1, 'miss_prob_far': 0.5,
                              'false_per_frame': 0.3})
    rng = np.random.default_rng(2)
    near = far = false = 0
    n = 4000
    for _ in range(n):
        scene = perceive(_states([[0.0, 5.0], [80.0, 0.0]]), np.zeros(2), 0.0, 0.0, rng, cfg)
        near += int(0 in scene.source)
        far += int(1 in scene.source)
        false += int((scene.source == -1).sum())
    assert 1 - near / n == pytest.approx(0.1 + 0.4 * 5 / 80, abs=0.02)
    assert 1 - far / n == pytest.approx(0.5, abs=0.03)
    assert false / n == pytest.approx(0.3, abs=0.03)


def test_latency_lags_the_relative_position():
    cfg = PerceptionConfig(**{**CLEAN, 'latency_s': 0.2})
    # An agent 20 m ahead at 10 m/s, ego at 25 m/s: closing at 15 m/s, seen 3 m farther.
    scene = perceive(_states([[20.0, 0.0]], speed=10.0), np.zeros(2), 0.0, 25.0,
                     np.random.default_rng(0), cfg)
    assert scene.boxes[0, 0] == pytest.approx(23.0)
    assert scene.velocity[0] == pytest.approx([10.0, 0.0])


def test_max_agents_keeps_the_nearest():
    cfg = PerceptionConfig(**{**CLEAN, 'max_agents': 3})
    scene = perceive(_states([[x, 0.0] for x in (50.0, 10.0, 30.0, 20.0, 40.0)]), np.zeros(2),
                     0.0, 0.0, np.random.default_rng(0), cfg)
    assert scene.source.tolist() == [1, 3, 2]
