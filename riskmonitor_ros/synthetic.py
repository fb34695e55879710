"""Synthetic token streams with a planted, learnable collision signal (for tests and samples).

Not a driving simulator: each drive has an ego speed and agents with a longitudinal gap, a
lateral offset and a closing speed; a frame is a collision frame when some agent is in the ego
corridor and reached within the horizon. The plan token encodes the ego state only and each
motion token encodes one agent's state under one mode, both through fixed random projections,
so the label needs the agents: a model that reads motion tokens can learn it and a plan-only
model cannot fully.
"""
from dataclasses import dataclass

import numpy as np

from riskmonitor_ros import bag

PLANNER_NAME = 'synthetic-tokens'
FRAME_PERIOD_NS = 100_000_000  # 10 Hz planner frames
SEQUENCE_GAP_NS = 10_000_000_000  # 10 s between drives, so sequences are separable
HORIZON_S = 3.0  # the planners' 3 s plan horizon
CORRIDOR_M = 2.0  # half width of the ego corridor (car width plus the 1 m safety distance)


@dataclass
class SyntheticSpec:
    """Shape and size of a synthetic token stream."""

    d: int = 256
    n_modes: int = 6
    max_agents: int = 8
    sequences: int = 10
    frames_per_sequence: int = 30
    seed: int = 0
    lateral_range_m: float = 12.0  # agents start within +-this of the ego path
    max_gap_m: float = 200.0  # and up to this far ahead; these two set the collision share
    projection_seed: int = 1234  # the "planner": fixed across bags so they share one encoding


def _projections(spec):
    rng = np.random.default_rng(spec.projection_seed)
    return (rng.normal(size=(4, spec.d)) / 2.0,  # ego features -> plan token
            rng.normal(size=(5, spec.d)) / 2.0)  # agent features (+ mode) -> motion token


def _quantize(x):
    # Coarse levels keep the float32 payload compressible in the committed sample bags.
    return (np.round(np.tanh(x) * 16) / 16).astype(np.float32)


def generate_frames(spec):
    """Yield (stamp_ns, tensors by topic) for every frame, drive after drive."""
    rng = np.random.default_rng(spec.seed)
    w_plan, w_motion = _projections(spec)
    stamp = 1_700_000_000 * 10**9
    for _ in range(spec.sequences):
        speed = rng.uniform(5.0, 25.0)
        n_agents = int(rng.integers(0, spec.max_agents + 1))
        gap = rng.uniform(5.0, spec.max_gap_m, n_agents)
        lateral = rng.uniform(-spec.lateral_range_m, spec.lateral_range_m, n_agents)
        closing = rng.uniform(-5.0, 15.0, n_agents)
        lateral_rate = rng.uniform(-1.0, 1.0, n_agents)
        for _ in range(spec.frames_per_sequence):
            reach = (speed + closing) * HORIZON_S
            hit = (np.abs(lateral) < CORRIDOR_M) & (gap < reach) & (gap > 0)
            loss = float(hit.sum()) * (1.0 + rng.uniform())
            ego = np.array([speed / 10.0, 1.0, rng.normal(), rng.normal()])
            plan = _quantize(ego @ w_plan + rng.normal(0, 0.1, spec.d))
            feats = np.stack([gap / 30.0, lateral / 3.0, closing / 5.0,
                              np.ones(n_agents)], axis=1)  # (N_a, 4)
            modes = np.linspace(-1, 1, spec.n_modes)
            agent_modes = np.concatenate(
                [np.repeat(feats[:, None, :], spec.n_modes, 1),
                 np.broadcast_to(modes, (n_agents, spec.n_modes))[..., None]], axis=2)
            motion = _quantize(agent_modes @ w_motion
                               + rng.normal(0, 0.1, (n_agents, spec.n_modes, spec.d)))
            yield stamp, {
                bag.PLAN_TOKEN_TOPIC: plan[None, :],
                bag.MOTION_TOKENS_TOPIC: motion.reshape(n_agents * spec.n_modes, spec.d),
                bag.COLLISION_LOSS_TOPIC: np.array([[loss]], dtype=np.float32),
            }
            stamp += FRAME_PERIOD_NS
            # Agents move relative to the ego vehicle over one frame.
            gap = gap - closing * FRAME_PERIOD_NS * 1e-9
            lateral = lateral + lateral_rate * FRAME_PERIOD_NS * 1e-9
        stamp += SEQUENCE_GAP_NS


def write_bag(path, spec, overwrite=False):
    """Write a synthetic token bag and return the number of frames written."""
    custom = {
        bag.META_PLANNER: PLANNER_NAME,
        bag.META_D: str(spec.d),
        bag.META_N_MODES: str(spec.n_modes),
        'riskmonitor.synthetic_seed': str(spec.seed),
    }
    count = 0
    with bag.BagWriter(path, custom_data=custom, overwrite=overwrite) as writer:
        for stamp, tensors in generate_frames(spec):
            writer.write_frame(stamp, tensors)
            count += 1
    return count
