"""Scenario construction on highway-env: a scene's road, traffic, ego vehicle and scripted actors.

highway-env builds the road (and for nominal scenes its own traffic); the world then replaces
the environment's ego by ours, a kinematic `Vehicle` driven by our controller (or one of the
expert drivers of `sim/expert.py`), places the scene's actors and steps the road's simulation.
"""
from dataclasses import dataclass
import warnings

import numpy as np

from riskmonitor_ros.extras import missing_extra
from riskmonitor_bench.sim.expert import expert_class

try:
    import gymnasium as gym
    import highway_env  # noqa: F401  (registers the environments)
    from highway_env.vehicle.behavior import IDMVehicle
    from highway_env.vehicle.kinematics import Vehicle
    from highway_env.vehicle.objects import Obstacle
except ModuleNotFoundError as error:
    raise missing_extra('sim', 'the benchmark world', error) from error

ROUTE_LENGTH_M = 1500.0  # how far a route without destination is followed
SPAWN_PERIOD_S = 1.0  # nominal intersection: highway-env spawns and clears traffic every second
# highway-env's intersection environment overwrites these IDMVehicle class attributes; they
# are restored before every environment so that no run depends on the runs before it.
_IDM_CLASS_DEFAULTS = {k: getattr(IDMVehicle, k) for k in
                       ('DISTANCE_WANTED', 'COMFORT_ACC_MAX', 'COMFORT_ACC_MIN')}


@dataclass
class AgentStates:
    """True states of every other road user at one instant, world frame."""

    ids: np.ndarray  # (A,) int, stable within a run
    xy: np.ndarray  # (A, 2) m
    heading: np.ndarray  # (A,) rad
    speed: np.ndarray  # (A,) m/s
    size: np.ndarray  # (A, 2) length, width in m


def make_env(scene, seed):
    """Return the reset (unwrapped) highway-env environment of a scene."""
    for name, value in _IDM_CLASS_DEFAULTS.items():
        setattr(IDMVehicle, name, value)
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')
        env = gym.make(scene.env, config=dict(scene.env_config),
                       disable_env_checker=True).unwrapped
        env.reset(seed=int(seed))
    return env


def build_route(network, lane_index, destination=''):
    """Return the lane indices from lane_index to a destination node, or straight on."""
    route, length = [tuple(lane_index)], network.get_lane(lane_index).length
    plan = None
    if destination:
        path = network.shortest_path(lane_index[1], destination)
        if not path:
            raise ValueError(f'no path from {lane_index} to {destination!r}')
        plan = [(path[i], path[i + 1], None) for i in range(len(path) - 1)]
    while length < ROUTE_LENGTH_M and (plan is None or plan):
        current = network.get_lane(route[-1])
        nxt = network.next_lane(route[-1], route=list(plan) if plan else None,
                                position=current.position(current.length, 0))
        if nxt == route[-1]:
            break
        if plan:
            plan.pop(0)
        route.append(tuple(nxt))
        length += network.get_lane(nxt).length
    return route


def route_polyline(network, route, start_index, s, n_points, spacing_m):
    """Return (n_points, 2) world points along the route, `spacing_m` apart, from arc s."""
    points, i = [], start_index
    for k in range(n_points):
        target = s + spacing_m * (k + 1)
        while True:
            lane = network.get_lane(route[i])
            if target <= lane.length or i == len(route) - 1:
                break
            target -= lane.length
            s -= lane.length
            i += 1
        points.append(lane.position(target, 0.0))
    return np.asarray(points)


class World:
    """A running scene: the road, our ego vehicle, its route and the scene's scripted actors."""

    def __init__(self, scene, seed, expert=None):
        """expert: None, our controller drives the ego; or the name of an expert driver."""
        self.scene = scene
        self.rng = np.random.default_rng([int(seed), 7])  # jitter; the env has its own stream
        self.env = make_env(scene, seed)
        self.road = self.env.road
        self.network = self.road.network
        self.time = 0.0
        self._expert_class = None if expert is None else expert_class(expert)
        self._ids = {}
        self._next_spawn = SPAWN_PERIOD_S
        self.actor = None
        old_ego = self.env.vehicle
        self.road.vehicles.remove(old_ego)
        getattr(self, '_build_' + scene.kind)(old_ego)

    def _jitter(self, scale):
        """Return a jitter draw: normal with std `scale`, or uniform +-scale (NeuroNCAP's)."""
        if scale <= 0:
            return 0.0
        if self.scene.jitter_uniform:
            return float(self.rng.uniform(-scale, scale))
        return float(self.rng.normal(0.0, scale))

    def _place_ego(self, lane_index, s, speed, destination=''):
        lane = self.network.get_lane(lane_index)
        self.route = build_route(self.network, lane_index, destination)
        self.route_index = 0
        position, heading = lane.position(s, 0.0), lane.heading_at(s)
        if self._expert_class is not None:
            self.ego = self._expert_class(self.road, position, heading, speed,
                                          target_lane_index=tuple(lane_index),
                                          target_speed=self.scene.ego_speed,
                                          route=list(self.route), enable_lane_change=False)
        else:
            self.ego = Vehicle(self.road, position, heading, speed)
        self.target_speed = float(self.scene.ego_speed)
        self.road.vehicles.insert(0, self.ego)
        self.env.controlled_vehicles = [self.ego]

    def _ego_speed(self):
        return self.scene.ego_speed * (1.0 + self._jitter(self.scene.jitter_speed))

    def _build_nominal(self, old_ego):
        lane_index = old_ego.lane_index
        s = old_ego.lane.local_coordinates(old_ego.position)[0]
        speed = self.scene.ego_speed * (1.0 + self._jitter(0.05))
        self._place_ego(lane_index, s, speed, self.scene.destination)

    def _build_stationary(self, old_ego):
        sc = self.scene
        lane_index = ('0', '1', sc.ego_lane)
        lane = self.network.get_lane(lane_index)
        s_ego = lane.local_coordinates(old_ego.position)[0]
        s_actor = s_ego + sc.gap_m + self._jitter(sc.jitter_start_m)
        # A clean scene: no traffic in the ego lane between the ego and beyond the actor.
        self.road.vehicles = [
            v for v in self.road.vehicles
            if not (v.lane_index == lane_index
                    and s_ego - 30 < lane.local_coordinates(v.position)[0] < s_actor + 30)
            and np.linalg.norm(v.position - lane.position(s_ego, 0)) > 15]
        self._place_ego(lane_index, s_ego, self._ego_speed())
        position = lane.position(s_actor, self._jitter(sc.jitter_lateral_m))
        heading = lane.heading_at(s_actor) + self._jitter(sc.jitter_heading_rad)
        if sc.actor == 'obstacle':
            self.actor = Obstacle(self.road, position, heading)
            self.road.objects.append(self.actor)
        else:
            self.actor = Vehicle(self.road, position, heading, 0.0)
            self.road.vehicles.append(self.actor)

    def _build_frontal(self, old_ego):
        # NeuroNCAP's frontal target: an oncoming car in the ego lane, driving towards the ego
        # at constant speed; unbraked, the two meet `meet_s` (jittered) into the run.
        sc = self.scene
        self.road.vehicles = []
        s_ego = 30.0
        speed = self._ego_speed()
        self._place_ego(('a', 'b', 1), s_ego, speed)
        ego_lane = self.network.get_lane(('a', 'b', 1))
        meet_s = sc.meet_s + self._jitter(sc.jitter_timing_s)
        s_actor = s_ego + (speed + sc.actor_speed) * meet_s + self._jitter(sc.jitter_start_m)
        position = ego_lane.position(s_actor, self._jitter(sc.jitter_lateral_m))
        heading = ego_lane.heading_at(s_actor) + np.pi + self._jitter(sc.jitter_heading_rad)
        self.actor = Vehicle(self.road, position, heading, sc.actor_speed)
        self.road.vehicles.append(self.actor)

    def _build_side(self, old_ego):
        sc = self.scene
        self.road.vehicles = []
        lane_e = ('o0', 'ir0', 0)
        route_e = build_route(self.network, lane_e, 'o2')
        lane_c = ('o1', 'ir1', 0) if sc.cross_from == 'left' else ('o3', 'ir3', 0)
        route_c = build_route(self.network, lane_c, 'o3' if sc.cross_from == 'left' else 'o1')
        s_e, s_c = _conflict_arcs(self.network, route_e, route_c)
        speed = self._ego_speed()
        self._place_ego(lane_e, max(1.0, s_e - speed * sc.meet_s), speed, 'o2')
        actor_speed = sc.actor_speed * (1.0 + self._jitter(sc.jitter_speed))
        arrive_s = sc.meet_s + self._jitter(sc.jitter_timing_s)
        lane = self.network.get_lane(lane_c)
        s_actor = max(0.0, s_c - actor_speed * arrive_s)
        heading = lane.heading_at(s_actor) + self._jitter(sc.jitter_heading_rad)
        self.actor = Vehicle(self.road, lane.position(s_actor, 0.0), heading, actor_speed)
        self.road.vehicles.append(self.actor)

    def step(self, dt):
        """Advance the simulation by dt seconds (the ego's action is set beforehand)."""
        self.road.act()
        self.road.step(dt)
        self.time += dt
        if self.scene.kind == 'nominal' and self.scene.env.startswith('intersection'):
            if self.time >= self._next_spawn:
                self._next_spawn += SPAWN_PERIOD_S
                self.env._clear_vehicles()
                self.env._spawn_vehicle(
                    spawn_probability=self.env.config['spawn_probability'])
        self._advance_route()

    def _advance_route(self):
        while self.route_index < len(self.route) - 1:
            lane = self.network.get_lane(self.route[self.route_index])
            if lane.local_coordinates(self.ego.position)[0] < lane.length:
                break
            self.route_index += 1

    def route_points(self, n_points, spacing_m):
        """Return (n_points, 2) world points of the ego route ahead."""
        lane = self.network.get_lane(self.route[self.route_index])
        s = lane.local_coordinates(self.ego.position)[0]
        return route_polyline(self.network, self.route, self.route_index, s, n_points,
                              spacing_m)

    def agent_states(self) -> AgentStates:
        """Return the true states of every road user but the ego."""
        others = [v for v in self.road.vehicles if v is not self.ego]
        others += [o for o in self.road.objects if o.solid and o.collidable]
        ids = []
        for obj in others:
            if id(obj) not in self._ids:
                self._ids[id(obj)] = (obj, len(self._ids))  # keep obj: its id() stays unique
            ids.append(self._ids[id(obj)][1])
        return AgentStates(
            ids=np.asarray(ids, dtype=np.int64),
            xy=np.asarray([o.position for o in others], dtype=np.float64).reshape(-1, 2),
            heading=np.asarray([o.heading for o in others], dtype=np.float64),
            speed=np.asarray([o.speed for o in others], dtype=np.float64),
            size=np.asarray([(o.LENGTH, o.WIDTH) for o in others],
                            dtype=np.float64).reshape(-1, 2))

    @property
    def crashed(self):
        """Return whether the ego has collided."""
        return bool(self.ego.crashed)


def _conflict_arcs(network, route_a, route_b, step_m=0.5):
    """Return the arc lengths along two routes' first lanes where their centre lines cross."""
    def sample(route):
        points, arcs, base = [], [], 0.0
        for index in route[:3]:
            lane = network.get_lane(index)
            s = np.arange(0.0, lane.length, step_m)
            points += [lane.position(x, 0.0) for x in s]
            arcs += list(base + s)
            base += lane.length
        return np.asarray(points), np.asarray(arcs)

    pa, sa = sample(route_a)
    pb, sb = sample(route_b)
    dist = np.linalg.norm(pa[:, None, :] - pb[None, :, :], axis=-1)
    i, j = np.unravel_index(np.argmin(dist), dist.shape)
    return float(sa[i]), float(sb[j])
