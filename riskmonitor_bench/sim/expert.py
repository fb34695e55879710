"""The expert drivers the planner imitates: highway-env's IDM, and IDM that also yields.

highway-env's `IDMVehicle` reacts to the vehicle ahead in its own lane only. None of highway-env's
drivers yields, so at an intersection or a roundabout the IDM expert drives on into traffic
that crosses its path, and the planner that imitates it learns to do the same.

`YieldingIDMVehicle` adds one rule to IDM. Every other road user ahead of or beside the ego is
extrapolated at constant velocity over the next 4 s, and the ego along its route at its own
speed (at least 3 m/s, so that a stopped ego still looks ahead). Where the two come within
3.5 m of each other, the ego treats the point it would have reached by then as a stopped
vehicle ahead: IDM's interaction term with that gap. The ego takes the lower of the two
accelerations, and it brakes to a stop but never reverses.
"""
import numpy as np

from riskmonitor_ros.extras import missing_extra
from riskmonitor_bench.sim.scenarios import EXPERTS, SIM_DT_S

try:
    from highway_env.vehicle.behavior import IDMVehicle
except ModuleNotFoundError as error:
    raise missing_extra('sim', 'the benchmark world', error) from error

HORIZON_S = np.arange(0.5, 4.01, 0.5)  # look-ahead steps of the yielding rule
CONFLICT_RADIUS_M = 3.5  # centre distance that counts as a conflict (adjacent lanes are 4 m)
LOOK_RANGE_M = 70.0
MIN_LOOK_SPEED = 3.0  # m/s
STANDOFF_M = 3.0  # the virtual stopped vehicle stands this far before the conflict point
SAME_LANE_HEADING_RAD = np.radians(20.0)
SAME_LANE_OFFSET_M = 2.5


class YieldingIDMVehicle(IDMVehicle):
    """IDM that also yields to road users predicted to cross its path (module docstring)."""

    def conflict_time(self):
        """Return the first look-ahead time (s) of a predicted conflict, or None."""
        look_speed = max(self.speed, MIN_LOOK_SPEED)
        ego_path = np.asarray([
            self.road.network.position_heading_along_route(
                self.route or [self.lane_index],
                self.lane.local_coordinates(self.position)[0] + look_speed * t, 0,
                self.lane_index)[0]
            for t in HORIZON_S])
        direction = self.direction
        normal = np.array([-direction[1], direction[0]])
        first = None
        for other in list(self.road.vehicles) + list(self.road.objects):
            if other is self or not getattr(other, 'collidable', True):
                continue
            offset = other.position - self.position
            if (np.dot(offset, offset) > LOOK_RANGE_M ** 2
                    or np.dot(offset, direction) < -STANDOFF_M):
                continue  # far away, or behind: the traffic behind is its own business
            turn = (other.heading - self.heading + np.pi) % (2 * np.pi) - np.pi
            lateral = abs(np.dot(offset, normal))
            if abs(turn) < SAME_LANE_HEADING_RAD and lateral < SAME_LANE_OFFSET_M:
                continue  # ahead in the same lane, the same way: IDM's own front vehicle
            path = other.position + np.outer(HORIZON_S, other.velocity)
            hit = np.flatnonzero(np.linalg.norm(ego_path - path, axis=1) < CONFLICT_RADIUS_M)
            if hit.size and (first is None or hit[0] < first):
                first = int(hit[0])
        return None if first is None else float(HORIZON_S[first])

    def yielding_acceleration(self):
        """Return IDM's acceleration behind a stopped vehicle at the predicted conflict."""
        t = self.conflict_time()
        if t is None:
            return np.inf
        gap = max(max(self.speed, MIN_LOOK_SPEED) * t - STANDOFF_M, 0.5)
        speed = max(self.speed, 0.0)
        target = max(getattr(self, 'target_speed', 0.0), 1e-3)
        desired = (self.DISTANCE_WANTED + speed * self.TIME_WANTED
                   + speed ** 2 / (2 * np.sqrt(-self.COMFORT_ACC_MAX * self.COMFORT_ACC_MIN)))
        return self.COMFORT_ACC_MAX * (1 - (speed / target) ** self.DELTA
                                       - (desired / gap) ** 2)

    def acceleration(self, ego_vehicle, front_vehicle=None, rear_vehicle=None):
        """IDM's acceleration; for this vehicle itself also the yielding rule's, the lower."""
        acc = super().acceleration(ego_vehicle, front_vehicle, rear_vehicle)
        if ego_vehicle is self:
            acc = min(acc, self.yielding_acceleration())
            acc = max(acc, -max(self.speed, 0.0) / SIM_DT_S)  # stop, never reverse
        return acc


def expert_class(name):
    """Return the vehicle class of an expert driver by name."""
    if name not in EXPERTS:
        raise ValueError(f'expert must be one of {EXPERTS}, got {name!r}')
    return YieldingIDMVehicle if name == 'yielding' else IDMVehicle
