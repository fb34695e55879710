"""Where the benchmark world's bundled files live: the planner weights, beside the monitor's."""
from pathlib import Path

from riskmonitor_ros.resources import DEFAULT_CHECKPOINT, SOURCE_BAGS

PLANNER_PATH = Path(__file__).resolve().parent / 'data' / 'planner.safetensors'
# One planner per perception profile, each trained under the perception it will see
# (`riskmonitor sim train-planner --perception P`).
PLANNERS = {'ideal': PLANNER_PATH,
            'uniad': Path(__file__).resolve().parent / 'data' / 'planner_uniad.safetensors'}
# The world of the bundled checkpoint and sample bags: their tokens are those of this
# profile's planner, and the checkpoint reads no other planner's. `uniad`: the world a
# learned planner lives in, where the fused monitor is the best on validation
# (docs/evaluation.md). The `sim` verbs run in it unless told otherwise.
DEFAULT_PERCEPTION = 'uniad'
DEFAULT_PLANNER = PLANNERS[DEFAULT_PERCEPTION]


def planner_for(profile):
    """Return the bundled planner trained under a perception profile; KeyError if none is."""
    if profile not in PLANNERS:
        raise KeyError(f'no bundled planner was trained under perception {profile!r}: train '
                       f'one (riskmonitor sim train-planner --perception {profile} --out P) '
                       'and pass --planner P')
    return PLANNERS[profile]


__all__ = ['DEFAULT_CHECKPOINT', 'DEFAULT_PERCEPTION', 'DEFAULT_PLANNER', 'PLANNER_PATH',
           'PLANNERS', 'planner_for', 'SOURCE_BAGS']
