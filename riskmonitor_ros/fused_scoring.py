"""The fused monitor in offline scoring: a bag's scored frames joined with its geometry topics.

What the node does with a fused checkpoint, on a bag: a frame whose stamp has all four of the
planner's geometry topics (fusion.KINDS, the bags' /planner/* PREDICTION_TOPICS) is checked as
the node checks it (fusion.check_geometry, N_a equal to the motion tokens') and scored by the
stacker on the tokens' risk, and brakes at the fusion's threshold; a frame without them is
scored by the tokens alone, and says so (`inputs`). The geometry is read in a pass of its own
after the tokens were scored, in the process that runs the brake policy, so one process and
worker processes fuse the same frames alike. Stamps are matched exactly, as the node's default
slop_s = 0 pairs them. ROS-free.
"""
from dataclasses import dataclass

import numpy as np

from riskmonitor_ros import bag, fusion
from riskmonitor_ros.tokens import TokenContractError

FUSED, TOKENS = 'tokens+geometry', 'tokens'  # what scored a frame: the node's status `inputs`
TOPICS = dict(zip(fusion.KINDS, bag.PREDICTION_TOPICS))  # kind -> the bags' topic
CHUNK = 1024  # geometry frames held before their geometric scores are taken


@dataclass
class GeometryInputs:
    """How offline scoring applies a checkpoint's fused monitor (the node's geometry_inputs)."""

    fusion: fusion.Fusion
    n_modes: int  # N_m of the checkpoint, which the mode scores must match
    required: bool = False  # every frame must have its geometry ('required'; else 'auto')

    @property
    def threshold(self):
        """Return the brake threshold of fused frames (the node's fused_threshold)."""
        return float(self.fusion.threshold)


def missing_topics(info):
    """Return the geometry topics a bag (bag.BagInfo) does not have."""
    return [t for t in bag.PREDICTION_TOPICS if t not in info.topics]


def check_required(path, info):
    """Raise bag.BagError if a bag lacks a geometry topic that --geometry required needs."""
    missing = missing_topics(info)
    if missing:
        raise bag.BagError(f'{path}: no {", ".join(missing)}; --geometry required fuses '
                           "every frame with the planner's geometry (auto scores such frames "
                           'by the tokens alone)')


def fuse(path, stamp_ns, n_agents, token_risk, inputs, allow_truncated=False):
    """Return (risk (F,) float64, fused (F,) bool) of a bag's scored frames.

    stamp_ns, n_agents, token_risk (F,): the frames as scored from their tokens. A fused frame's
    risk is the stacker's, the others' their token risk. Raises bag.BagError for malformed
    geometry and, with inputs.required, for a frame without geometry.
    """
    token_risk = np.asarray(token_risk, np.float64)
    frames_of = {}  # stamp -> indices of the frames with it
    for i, stamp in enumerate(np.asarray(stamp_ns).tolist()):
        frames_of.setdefault(stamp, []).append(i)
    fused = np.zeros(token_risk.size, bool)
    scores = np.zeros((token_risk.size, 3))  # RBD all, RBD top, GMM (fusion.geometric_scores)
    info = bag.read_info(path, allow_truncated=allow_truncated)
    if not missing_topics(info):
        pending = []  # (frame index, Geometry)

        def flush():
            index = [i for i, _ in pending]
            scores[index] = fusion.geometric_scores([g for _, g in pending],
                                                    inputs.fusion.sigma0)
            fused[index] = True
            pending.clear()
        for frame in bag.iter_frames(path, bag.PREDICTION_TOPICS,
                                     allow_truncated=allow_truncated):
            for i in frames_of.get(frame.stamp_ns, ()):
                arrays = {kind: frame.tensors[topic] for kind, topic in TOPICS.items()}
                try:
                    geometry = fusion.check_geometry(arrays, inputs.n_modes, frame.stamp_ns,
                                                     TOPICS, n_agents=int(n_agents[i]))
                except TokenContractError as err:
                    raise bag.BagError(f'{path}: {err}') from err
                pending.append((i, geometry))
            if len(pending) >= CHUNK:
                flush()
        if pending:
            flush()
    if inputs.required and not fused.all():
        without = np.flatnonzero(~fused)
        raise bag.BagError(f'{path}: {without.size} of {fused.size} frames have no planner '
                           f'geometry ({", ".join(bag.PREDICTION_TOPICS)}), the first at stamp '
                           f'{int(stamp_ns[without[0]])}; --geometry required fuses every frame')
    risk = token_risk.copy()
    if fused.any():
        risk[fused] = inputs.fusion.risk(token_risk[fused], scores[fused])
    return risk, fused


def thresholds(fused, inputs, token_threshold):
    """Return each frame's brake threshold: the fusion's where fused, else the tokens'."""
    return np.where(fused, inputs.threshold, float(token_threshold))


def counts(fused):
    """Return {inputs: frames} of a fused mask, as summaries report them."""
    n = int(np.count_nonzero(fused))
    return {FUSED: n, TOKENS: int(np.size(fused)) - n}
