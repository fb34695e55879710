"""The benchmark's scenes as data: one row per scene, split into disjoint train/val/test scenes.

Safety-critical scenes follow NeuroNCAP's three types: `stationary` (a stopped vehicle or an
obstacle in the ego lane), `frontal` (an oncoming vehicle drifting into the ego lane of a two-way
road) and `side` (a vehicle crossing the ego path at an intersection, ignoring priority).
`nominal` scenes are highway-env's own traffic (highway, merge, roundabout, intersection, two-way
road) and play the role of nuScenes. Every run of a scene draws seeded jitter (start position,
speeds, heading, actor timing), as NeuroNCAP does.
"""
from dataclasses import dataclass, field

KINDS = ('stationary', 'frontal', 'side', 'nominal')
CRITICAL_KINDS = KINDS[:3]
SPLITS = ('train', 'val', 'test')
SIM_DT_S = 0.1  # highway-env simulation (and control) step of every scene
EXPERTS = ('idm', 'yielding')  # the expert drivers the planner can imitate (sim/expert.py)


@dataclass(frozen=True)
class Scene:
    """One scene: a road layout of a highway-env environment, speeds, gaps and jitter."""

    name: str
    kind: str
    split: str
    env: str  # highway-env environment id: its road (and for nominal scenes its traffic)
    ego_speed: float  # m/s, also the planner's target speed (the route's speed setting)
    duration_s: float = 12.0
    env_config: dict = field(default_factory=dict)  # overrides of the environment's config
    ego_lane: int = 0  # lane id of the ego on multi-lane roads
    gap_m: float = 0.0  # stationary / frontal: start distance to the actor along the road
    actor: str = 'vehicle'  # stationary: a stopped 'vehicle' (5 x 2 m) or an 'obstacle' (2 x 2 m)
    actor_speed: float = 0.0  # frontal / side: m/s
    drift_deg: float = 8.0  # frontal: heading offset while drifting into the ego lane
    warning_s: float = 2.5  # frontal: time from the end of the drift to the meeting
    meet_s: float = 6.0  # side: time until ego and crossing vehicle reach the conflict point
    cross_from: str = 'left'  # side: the crossing vehicle's approach, 'left' or 'right'
    destination: str = ''  # nominal roundabout / intersection: the ego's exit node
    # Per-run jitter (standard deviations): start position along the road, relative speed,
    # actor heading and actor timing.
    jitter_start_m: float = 4.0
    jitter_speed: float = 0.08
    jitter_heading_rad: float = 0.02
    jitter_timing_s: float = 0.4


def _stationary(name, split, lanes, speed, gap, actor='vehicle', traffic=0, lane=0):
    return Scene(name, 'stationary', split, 'highway-fast-v0', speed, duration_s=10.0,
                 env_config={'lanes_count': lanes, 'vehicles_count': traffic},
                 ego_lane=lane, gap_m=gap, actor=actor)


def _frontal(name, split, speed, actor_speed, gap, drift_deg=8.0, warning_s=2.5):
    return Scene(name, 'frontal', split, 'two-way-v0', speed, duration_s=10.0, gap_m=gap,
                 actor_speed=actor_speed, drift_deg=drift_deg, warning_s=warning_s)


def _side(name, split, speed, actor_speed, cross_from, meet_s=6.0):
    return Scene(name, 'side', split, 'intersection-v1', speed, duration_s=10.0,
                 actor_speed=actor_speed, cross_from=cross_from, meet_s=meet_s,
                 jitter_timing_s=0.3)


def _nominal(name, split, env, speed, duration_s=15.0, destination='', **env_config):
    return Scene(name, 'nominal', split, env, speed, duration_s=duration_s,
                 env_config=env_config, destination=destination)


SCENES = (
    _stationary('stationary-2lane-20', 'train', 2, 20.0, 80.0),
    _stationary('stationary-3lane-obstacle-25', 'train', 3, 25.0, 100.0, 'obstacle', lane=1),
    _stationary('stationary-3lane-traffic-28', 'train', 3, 28.0, 120.0, traffic=6, lane=2),
    _stationary('stationary-4lane-16', 'val', 4, 16.0, 60.0, lane=1),
    _stationary('stationary-2lane-obstacle-23', 'test', 2, 23.0, 90.0, 'obstacle', lane=1),
    _stationary('stationary-3lane-traffic-30', 'test', 3, 30.0, 130.0, traffic=6, lane=0),
    _frontal('frontal-20-15', 'train', 20.0, 15.0, 130.0),
    _frontal('frontal-25-20', 'train', 25.0, 20.0, 170.0, drift_deg=6.0),
    _frontal('frontal-15-25', 'train', 15.0, 25.0, 150.0, warning_s=2.0),
    _frontal('frontal-22-18', 'val', 22.0, 18.0, 150.0, drift_deg=7.0),
    _frontal('frontal-18-22', 'test', 18.0, 22.0, 140.0, warning_s=2.2),
    _frontal('frontal-27-15', 'test', 27.0, 15.0, 170.0, drift_deg=10.0),
    _side('side-left-10-10', 'train', 10.0, 10.0, 'left'),
    _side('side-right-12-9', 'train', 12.0, 9.0, 'right'),
    _side('side-left-9-13', 'train', 9.0, 13.0, 'left', meet_s=5.0),
    _side('side-right-11-12', 'val', 11.0, 12.0, 'right'),
    _side('side-left-12-8', 'test', 12.0, 8.0, 'left', meet_s=7.0),
    _side('side-right-8-11', 'test', 8.0, 11.0, 'right', meet_s=5.5),
    _nominal('highway-3lane', 'train', 'highway-fast-v0', 25.0, lanes_count=3,
             vehicles_count=25, vehicles_density=1.0),
    _nominal('highway-2lane', 'val', 'highway-fast-v0', 22.0, lanes_count=2,
             vehicles_count=18, vehicles_density=1.2),
    _nominal('highway-4lane-dense', 'test', 'highway-fast-v0', 25.0, lanes_count=4,
             vehicles_count=35, vehicles_density=1.5),
    _nominal('merge', 'train', 'merge-v0', 25.0),
    _nominal('merge-slow', 'val', 'merge-v0', 20.0),
    _nominal('merge-fast', 'test', 'merge-v0', 26.0),
    _nominal('roundabout-north', 'train', 'roundabout-v0', 8.0, destination='nxs'),
    _nominal('roundabout-east', 'val', 'roundabout-v0', 8.0, destination='exs'),
    _nominal('roundabout-west', 'test', 'roundabout-v0', 8.0, destination='wxs'),
    _nominal('intersection-left', 'train', 'intersection-v1', 9.0, destination='o1',
             initial_vehicle_count=6, spawn_probability=0.3),
    _nominal('intersection-straight', 'val', 'intersection-v1', 9.0, destination='o2',
             initial_vehicle_count=5, spawn_probability=0.25),
    _nominal('intersection-right', 'test', 'intersection-v1', 9.0, destination='o3',
             initial_vehicle_count=6, spawn_probability=0.3),
    # two-way-v0's own traffic ahead drives at 24 +- 2 m/s in the ego lane.
    _nominal('two-way', 'train', 'two-way-v0', 20.0),
    _nominal('two-way-slow', 'val', 'two-way-v0', 18.0),
    _nominal('two-way-fast', 'test', 'two-way-v0', 22.0),
    # The other two intersection manoeuvres in train, as nuScenes' train scenes hold every kind
    # of turn. Appended last so that the scenes above keep their run seeds.
    _nominal('intersection-straight-busy', 'train', 'intersection-v1', 9.0, destination='o2',
             initial_vehicle_count=7, spawn_probability=0.35),
    _nominal('intersection-right-quiet', 'train', 'intersection-v1', 9.0, destination='o3',
             initial_vehicle_count=4, spawn_probability=0.2),
)
SCENES_BY_NAME = {s.name: s for s in SCENES}


def scene(name: str) -> Scene:
    """Return the scene called `name`."""
    try:
        return SCENES_BY_NAME[name]
    except KeyError:
        raise ValueError(f'no scene {name!r}; scenes: {", ".join(SCENES_BY_NAME)}') from None


def select(split: str, kinds) -> list[Scene]:
    """Return the scenes of a split whose kind is in `kinds`, in table order."""
    if split not in SPLITS:
        raise ValueError(f'split must be one of {SPLITS}, got {split!r}')
    kinds = (kinds,) if isinstance(kinds, str) else tuple(kinds)
    unknown = set(kinds) - set(KINDS)
    if unknown:
        raise ValueError(f'unknown scenario kinds {sorted(unknown)}; kinds: {KINDS}')
    return [s for s in SCENES if s.split == split and s.kind in kinds]


SETS = ('nominal', 'critical', 'all') + CRITICAL_KINDS


def set_kinds(set_name: str) -> tuple:
    """Return the kinds of a scenario set: 'nominal', 'critical', 'all' or one kind."""
    if set_name == 'critical':
        return CRITICAL_KINDS
    if set_name == 'all':
        return KINDS
    if set_name in KINDS:
        return (set_name,)
    raise ValueError(f'set must be one of {SETS}, got {set_name!r}')
