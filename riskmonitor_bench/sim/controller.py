"""Waypoint tracking on highway-env's kinematic bicycle: pure pursuit and a speed loop.

The plan (waypoints 0.5 s apart, ego frame of the planning instant) is fixed in the world frame
when it arrives; between planner frames the controller runs at the simulation rate. A brake
input overrides the longitudinal command with the maximum deceleration, as in the paper's
closed-loop test.
"""
from dataclasses import asdict, dataclass

import numpy as np

# highway-env's Vehicle: slip angle beta = atan(tan(steering) / 2), yaw rate
# v * sin(beta) / (LENGTH / 2).
HALF_LENGTH_M = 2.5


@dataclass
class ControllerConfig:
    """Tracking gains and actuator limits."""

    max_accel: float = 4.0  # m/s^2
    max_decel: float = 8.0  # m/s^2, also the brake override (about 0.8 g, emergency braking)
    max_steering: float = np.pi / 4  # rad, highway-env's ContinuousAction default range
    lookahead_min_m: float = 4.0
    lookahead_time_s: float = 0.6  # lookahead distance = max(min, speed x this)
    speed_gain: float = 2.0  # 1/s
    speed_preview_s: float = 0.3  # track the plan's speed this far ahead

    def to_dict(self):
        """Return the parameters as a dict."""
        return asdict(self)


class WaypointTracker:
    """Track the latest plan; `control` returns (acceleration, steering) for the current state."""

    def __init__(self, cfg=ControllerConfig(), dt_plan=0.5):
        self.cfg = cfg
        self.dt_plan = dt_plan
        self.path = None

    def set_plan(self, plan_xy, ego_xy, ego_heading, time_s):
        """Fix ego-frame waypoints (T, 2) of a plan made at (ego_xy, ego_heading, time_s)."""
        c, s = np.cos(ego_heading), np.sin(ego_heading)
        world = np.asarray(ego_xy) + np.asarray(plan_xy) @ np.array([[c, s], [-s, c]])
        self.path = np.vstack([np.asarray(ego_xy, dtype=np.float64), world])  # (T + 1, 2)
        seg = np.linalg.norm(np.diff(self.path, axis=0), axis=1)
        self.arc = np.r_[0.0, np.cumsum(seg)]
        self.speeds = seg / self.dt_plan  # planned speed over each 0.5 s step
        self.plan_time = time_s

    def _target_speed(self, time_s):
        tau = time_s - self.plan_time + self.cfg.speed_preview_s
        k = int(np.clip(tau // self.dt_plan, 0, len(self.speeds) - 1))
        return float(self.speeds[k])

    def _lookahead_point(self, xy, distance):
        seg = np.diff(self.path, axis=0)
        rel = xy - self.path[:-1]
        length2 = np.maximum((seg ** 2).sum(1), 1e-9)
        u = np.clip((rel * seg).sum(1) / length2, 0.0, 1.0)
        nearest = self.path[:-1] + u[:, None] * seg
        k = int(np.argmin(np.linalg.norm(nearest - xy, axis=1)))
        s = self.arc[k] + u[k] * np.sqrt(length2[k]) + distance
        if s <= self.arc[-1]:
            return np.array([np.interp(s, self.arc, self.path[:, 0]),
                             np.interp(s, self.arc, self.path[:, 1])])
        last = seg[-1] if np.linalg.norm(seg[-1]) > 1e-6 else self.path[-1] - self.path[0]
        direction = last / max(np.linalg.norm(last), 1e-9)
        return self.path[-1] + direction * (s - self.arc[-1])

    def steering(self, xy, heading, speed):
        """Return the pure-pursuit steering angle towards the plan."""
        if self.path is None or self.arc[-1] < 1.0:  # a stopping plan: hold the wheel straight
            return 0.0
        distance = max(self.cfg.lookahead_min_m, speed * self.cfg.lookahead_time_s)
        target = self._lookahead_point(np.asarray(xy, dtype=np.float64), distance)
        d = target - xy
        alpha = np.arctan2(d[1], d[0]) - heading
        curvature = 2.0 * np.sin(alpha) / max(np.linalg.norm(d), 1e-6)
        beta = np.arcsin(np.clip(curvature * HALF_LENGTH_M, -1.0, 1.0))
        steering = np.arctan(2.0 * np.tan(beta))
        return float(np.clip(steering, -self.cfg.max_steering, self.cfg.max_steering))

    def control(self, xy, heading, speed, time_s, brake=False, dt=0.1):
        """Return (acceleration, steering); brake applies the maximum deceleration."""
        if self.path is None:
            return 0.0, 0.0
        if brake:
            accel = -self.cfg.max_decel
        else:
            accel = self.cfg.speed_gain * (self._target_speed(time_s) - speed)
            accel = float(np.clip(accel, -self.cfg.max_decel, self.cfg.max_accel))
        accel = max(accel, -speed / dt)  # stop at zero, never reverse
        return accel, self.steering(xy, heading, speed)
