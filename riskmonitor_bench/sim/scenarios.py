"""The benchmark's scenes as data: one row per scene, split into disjoint train/val/test scenes.

Safety-critical scenes follow NeuroNCAP's three types: `stationary` (a stopped vehicle or an
obstacle in the ego lane), `frontal` (an oncoming vehicle in the ego lane of a two-way road,
after NeuroNCAP's scenario files) and `side` (a vehicle crossing the ego path at an
intersection, ignoring priority). `nominal` scenes are highway-env's own traffic (highway,
merge, roundabout, intersection, two-way road) and play the role of nuScenes. Every run of a
scene draws seeded jitter (start position, speeds, heading, actor timing), as NeuroNCAP does.
The critical scenes come from a written rule (`critical_scenes`), fixed before any result.
"""
from dataclasses import dataclass, field

import numpy as np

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
    meet_s: float = 6.0  # frontal / side: time until ego and actor meet if neither acted
    cross_from: str = 'left'  # side: the crossing vehicle's approach, 'left' or 'right'
    destination: str = ''  # nominal roundabout / intersection: the ego's exit node
    # Per-run jitter (standard deviations, or half-widths when `jitter_uniform`): start
    # position along the road, relative speed, actor heading, actor timing, actor lateral
    # offset in its lane.
    jitter_start_m: float = 4.0
    jitter_speed: float = 0.08
    jitter_heading_rad: float = 0.02
    jitter_timing_s: float = 0.4
    jitter_lateral_m: float = 0.3
    jitter_uniform: bool = False  # NeuroNCAP draws its jitter uniformly


# NeuroNCAP's five frontal scenario files (scenarios/frontal/*.yaml of the neuro-ncap
# repository): the oncoming target's mean speed along its scripted waypoints (path length over
# the time between its first and last waypoint) and its uniform jitter, longitudinal and
# lateral, in m. Every run there lasts 8 s and its start is jittered by one 0.5 s frame.
NEURONCAP_FRONTAL = (
    ('0103', 4.88, 10.0, 0.75),  # 51.2 m in 10.5 s
    ('0106', 6.30, 10.0, 0.75),  # 100.8 m in 16 s
    ('0110', 8.31, 5.0, 0.50),  # 116.3 m in 14 s
    ('0346', 4.49, 3.0, 1.00),  # 24.7 m in 5.5 s
    ('0923', 6.59, 10.0, 1.00),  # 131.7 m in 20 s
)
NEURONCAP_RUN_S = 8.0
NEURONCAP_START_JITTER_S = 0.5
# The files script the target, not the ego (nuScenes' own drive). Unbraked, ego and target meet
# 6 s into the 8 s run: the target enters the 80 m perception range about 1 s in, and an ego
# that stops as soon as its 3 s plan overlaps the target has room before the run ends.
FRONTAL_MEET_S = 6.0
# The written rule of the critical scenes: per kind, scenes are independent draws of the
# kind's parameters (_draw_* below) from one seeded stream, the first `test` draws are the test
# scenes, the next `val` the val scenes, the rest train. NeuroNCAP has 10 stationary, 5
# frontal and 5 side scenarios; val holds half as many scenes as test, as nuScenes' val and
# NeuroNCAP's test do not exist here to copy.
SCENE_RULE_SEED = 2024
CRITICAL_SCENE_COUNTS = {
    'stationary': {'test': 10, 'val': 5, 'train': 10},
    'frontal': {'test': 5, 'val': 3, 'train': 6},
    'side': {'test': 5, 'val': 3, 'train': 6},
}


def _draw_stationary(name, split, rng, index):
    lanes = int(rng.integers(2, 5))
    speed = round(float(rng.uniform(16.0, 30.0)) * 2) / 2
    # The stopped car or obstacle stands 3.75-4.5 s ahead at the ego's speed (the ranges of
    # NeuroNCAP's stationary files' start distances at nuScenes speeds are not in the files).
    gap = round(speed * float(rng.uniform(3.75, 4.5)) / 5) * 5
    actor = 'vehicle' if rng.random() < 0.5 else 'obstacle'
    traffic = 6 if rng.random() < 0.5 else 0
    return Scene(name, 'stationary', split, 'highway-fast-v0', speed, duration_s=10.0,
                 env_config={'lanes_count': lanes, 'vehicles_count': traffic},
                 ego_lane=int(rng.integers(0, lanes)), gap_m=float(gap), actor=actor)


def _draw_frontal(name, split, rng, index):
    # After NeuroNCAP's frontal files (cycled): an oncoming target in the ego lane, driving
    # towards the ego at the file's speed with the file's jitter, over an 8 s run. The files
    # do not hold the ego's speed (nuScenes' own): urban speeds, 8-14 m/s.
    _, target_speed, longitudinal, lateral = NEURONCAP_FRONTAL[index % len(NEURONCAP_FRONTAL)]
    speed = round(float(rng.uniform(8.0, 14.0)) * 2) / 2
    return Scene(name, 'frontal', split, 'two-way-v0', speed, duration_s=NEURONCAP_RUN_S,
                 actor_speed=target_speed, meet_s=FRONTAL_MEET_S, jitter_start_m=longitudinal,
                 jitter_lateral_m=lateral, jitter_timing_s=NEURONCAP_START_JITTER_S,
                 jitter_uniform=True)


def _draw_side(name, split, rng, index):
    speed = round(float(rng.uniform(8.0, 12.0)) * 2) / 2
    actor_speed = round(float(rng.uniform(8.0, 13.0)) * 2) / 2
    cross_from = 'left' if rng.random() < 0.5 else 'right'
    return Scene(name, 'side', split, 'intersection-v1', speed, duration_s=10.0,
                 actor_speed=actor_speed, cross_from=cross_from,
                 meet_s=round(float(rng.uniform(5.0, 7.0)), 1), jitter_timing_s=0.3)


def settings_key(scene):
    """Return what makes a scene the scene it is: its settings without name, split, jitter."""
    return (scene.kind, scene.env, scene.ego_speed, scene.gap_m, scene.actor, scene.actor_speed,
            scene.meet_s, scene.cross_from, scene.destination, scene.ego_lane,
            tuple(sorted(scene.env_config.items())))


def critical_scenes(seed=SCENE_RULE_SEED, counts=None):
    """Return the critical scenes of the written rule: per kind, test draws, val, then train.

    A draw that repeats the settings of an earlier scene is drawn again, so no scene of one
    split reappears in another.
    """
    counts = counts or CRITICAL_SCENE_COUNTS
    draws = {'stationary': _draw_stationary, 'frontal': _draw_frontal, 'side': _draw_side}
    scenes, seen = [], set()
    for kind_index, kind in enumerate(CRITICAL_KINDS):
        rng = np.random.default_rng([seed, kind_index])
        index = 0
        for split in ('test', 'val', 'train'):
            for _ in range(counts[kind][split]):
                scene = draws[kind](f'{kind}-{index:02d}', split, rng, index)
                while settings_key(scene) in seen:
                    scene = draws[kind](f'{kind}-{index:02d}', split, rng, index)
                seen.add(settings_key(scene))
                scenes.append(scene)
                index += 1
    return tuple(scenes)


def _nominal(name, split, env, speed, duration_s=15.0, destination='', **env_config):
    return Scene(name, 'nominal', split, env, speed, duration_s=duration_s,
                 env_config=env_config, destination=destination)


# Nominal scenes: highway-env's own traffic. The train scenes are the planner's (it is trained
# on their expert runs). Every environment has two val and two test scenes; the second of
# each changes one setting of the first (speed or traffic) to a value inside the range of the
# train scenes, so that val and test cover the train scenes' range, not one point of it.
NOMINAL_SCENES = (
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
    # of turn.
    _nominal('intersection-straight-busy', 'train', 'intersection-v1', 9.0, destination='o2',
             initial_vehicle_count=7, spawn_probability=0.35),
    _nominal('intersection-right-quiet', 'train', 'intersection-v1', 9.0, destination='o3',
             initial_vehicle_count=4, spawn_probability=0.2),
    # The second val and test scene of every environment.
    _nominal('highway-3lane-sparse', 'val', 'highway-fast-v0', 25.0, lanes_count=3,
             vehicles_count=15, vehicles_density=0.8),
    _nominal('highway-2lane-dense', 'test', 'highway-fast-v0', 22.0, lanes_count=2,
             vehicles_count=25, vehicles_density=1.4),
    _nominal('merge-mid', 'val', 'merge-v0', 23.0),
    _nominal('merge-slower', 'test', 'merge-v0', 21.0),
    _nominal('roundabout-east-fast', 'val', 'roundabout-v0', 10.0, destination='exs'),
    _nominal('roundabout-west-fast', 'test', 'roundabout-v0', 10.0, destination='wxs'),
    _nominal('intersection-left-quiet', 'val', 'intersection-v1', 9.0, destination='o1',
             initial_vehicle_count=4, spawn_probability=0.2),
    _nominal('intersection-straight-test', 'test', 'intersection-v1', 9.0, destination='o2',
             initial_vehicle_count=6, spawn_probability=0.3),
    _nominal('two-way-mid', 'val', 'two-way-v0', 21.0),
    _nominal('two-way-slower', 'test', 'two-way-v0', 19.0),
)
SCENES = critical_scenes() + NOMINAL_SCENES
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
