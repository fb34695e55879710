"""Waypoint tracking on highway-env's kinematic vehicle; the brake override."""
from highway_env.vehicle.kinematics import Vehicle
import numpy as np
import pytest

from riskmonitor_bench.sim.controller import ControllerConfig, WaypointTracker
from riskmonitor_bench.sim.perception import to_ego_frame


def _drive(path_fn, seconds, speed=10.0, brake=False):
    """Track a world path fn(t) -> (x, y) re-planned every 0.5 s; return (errors, speeds)."""
    vehicle = Vehicle(None, np.array([0.0, 0.0]), 0.0, speed)
    tracker = WaypointTracker(ControllerConfig())
    errors, speeds, t = [], [], 0.0
    while t < seconds - 1e-9:
        if round(t / 0.1) % 5 == 0:
            future = np.array([path_fn(t + 0.5 * (k + 1)) for k in range(6)])
            local, _ = to_ego_frame(future, 0.0, vehicle.position, vehicle.heading)
            tracker.set_plan(local, vehicle.position, vehicle.heading, t)
        accel, steering = tracker.control(vehicle.position, vehicle.heading, vehicle.speed, t,
                                          brake)
        vehicle.act({'acceleration': accel, 'steering': steering})
        vehicle.step(0.1)
        t += 0.1
        errors.append(np.linalg.norm(vehicle.position - np.asarray(path_fn(t))))
        speeds.append(vehicle.speed)
    return np.array(errors), np.array(speeds)


def test_follows_a_straight_path_and_its_speed():
    errors, speeds = _drive(lambda t: (10.0 * t, 2.0), 10.0)  # 2 m lateral offset at start
    assert errors[-20:].max() < 1.5
    assert speeds[-20:] == pytest.approx(10.0, abs=0.5)


def test_follows_a_curve():
    radius, speed = 40.0, 8.0

    def arc(t):
        a = speed * t / radius
        return radius * np.sin(a), radius * (1 - np.cos(a))

    errors, _ = _drive(arc, 12.0, speed)
    assert errors.max() < 2.0


def test_brake_gives_maximum_deceleration_and_stops_without_reversing():
    cfg = ControllerConfig()
    _, speeds = _drive(lambda t: (20.0 * t, 0.0), 3.0, speed=20.0, brake=True)
    decel = -np.diff(np.r_[20.0, speeds]) / 0.1
    assert decel[:10] == pytest.approx(cfg.max_decel, abs=1e-6)
    assert speeds.min() >= 0.0 and speeds[-1] == 0.0
