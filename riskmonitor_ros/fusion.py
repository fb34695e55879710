"""The fused monitor: the tokens' risk stacked with the geometry of the planner's own outputs.

Beside its tokens a planner publishes its plan, its agents' predicted trajectories with mode
scores and the perceived boxes. Two geometric risks read them (geometry.py): RBD, the plan's
collision loss against the predicted trajectories (the top mode, and every mode), and the
chained GMM probability. Where perception is good they are strong; where it misses and
mislocates, the tokens carry what geometry cannot. `Fusion` stacks them: a logistic model over
the monitor's (calibrated) risk as a logit and the three geometric scores, fitted on
validation frames after the monitor's training, with its own brake threshold (max F1 on those
frames). It lives in the checkpoint's record (`info['fusion']`), which the node reads; the
benchmark's `RiskMonitor + geometry` row is the same model. ROS-free.

The contract of the four prediction tensors (the bags' /planner/* topics), one frame:
plan_waypoints N_T x 2, agent_trajectories (N_a * N_m) x (N_T * 2) agent-major, mode_scores
N_a x N_m probabilities, agent_boxes N_a x 5 (x, y, length, width, heading), ego frame.
"""
from dataclasses import asdict, dataclass, field

import numpy as np
import torch

from riskmonitor_ros import bag, geometry, metrics, thresholds
from riskmonitor_ros.tokens import TokenContractError

WAYPOINTS, TRAJECTORIES, MODE_SCORES, BOXES = (
    'plan_waypoints', 'agent_trajectories', 'mode_scores', 'agent_boxes')
KINDS = (WAYPOINTS, TRAJECTORIES, MODE_SCORES, BOXES)
# Where a fused monitor takes the geometry from: the node's geometry_inputs, score's --geometry.
GEOMETRY_INPUTS = ('auto', 'required', 'off')
FEATURES = ('riskmonitor_logit', 'rbd_all_log1p', 'rbd_top_log1p', 'gmm_logit')
# GMM's sigma0 candidates, m^2: a step-1 standard deviation from 0.22 m to 4.5 m.
SIGMA0_GRID = tuple(float(s) for s in np.geomspace(0.05, 20.0, 25))
CV_FOLDS = 5  # folds of the stacker's cross-validated validation AP (by sequence)
PROBABILITY_EPS = 1e-6


@dataclass
class Geometry:
    """The planner's explicit outputs of one frame, validated."""

    plan_waypoints: np.ndarray  # (N_T, 2)
    trajectories: np.ndarray  # (N_a, N_m, N_T, 2)
    mode_scores: np.ndarray  # (N_a, N_m)
    boxes: np.ndarray  # (N_a, 5)


def check_geometry(arrays, n_modes, stamp_ns=None, topics=None, n_agents=None):
    """Return the Geometry of one frame's four (height, width) tensors {kind: array}.

    Raises TokenContractError (reason 'shape' or 'range') on inconsistent shapes, on N_a other
    than `n_agents` (the motion tokens', when given) or on mode scores outside [0, 1];
    `topics` {kind: name} names the topic in the message.
    """
    topics = topics or {k: k for k in KINDS}

    def fail(kind, what, reason='shape'):
        raise TokenContractError(what, topics[kind], stamp_ns, reason)

    waypoints = np.asarray(arrays[WAYPOINTS], np.float32)
    if waypoints.ndim != 2 or waypoints.shape[1] != 2 or not len(waypoints):
        fail(WAYPOINTS, f'plan waypoints are {" x ".join(map(str, waypoints.shape))}, '
                        'expected N_T x 2')
    n_steps = waypoints.shape[0]
    boxes = np.asarray(arrays[BOXES], np.float32)
    if boxes.ndim != 2 or boxes.shape[1] != 5:
        fail(BOXES, f'agent boxes are {" x ".join(map(str, boxes.shape))}, expected N_a x 5')
    if n_agents is not None and boxes.shape[0] != n_agents:
        fail(BOXES, f'{boxes.shape[0]} agent boxes, but the motion tokens hold {n_agents} '
                    'agents')
    n_agents = boxes.shape[0]
    scores = np.asarray(arrays[MODE_SCORES], np.float32)
    if scores.shape != (n_agents, n_modes) and not (n_agents == 0 and scores.size == 0):
        fail(MODE_SCORES, f'mode scores are {" x ".join(map(str, scores.shape))}, expected '
                          f'{n_agents} x {n_modes} (N_a of the boxes x N_m)')
    if scores.size and ((scores < 0) | (scores > 1)).any():
        fail(MODE_SCORES, 'mode scores outside [0, 1]', 'range')
    trajectories = np.asarray(arrays[TRAJECTORIES], np.float32)
    expected = (n_agents * n_modes, n_steps * 2)
    if trajectories.shape != expected and not (n_agents == 0 and trajectories.size == 0):
        fail(TRAJECTORIES, f'agent trajectories are '
                           f'{" x ".join(map(str, trajectories.shape))}, expected '
                           f'{expected[0]} x {expected[1]} ((N_a * N_m) x (N_T * 2))')
    return Geometry(waypoints, trajectories.reshape(n_agents, n_modes, n_steps, 2),
                    scores.reshape(n_agents, n_modes), boxes)


def load_geometry(data, n_modes):
    """Return the Geometry of every frame of a TokenDataset, from its bags' prediction topics.

    Raises bag.BagError for a frame without them, TokenContractError for a malformed one.
    """
    topics = dict(zip(KINDS, bag.PREDICTION_TOPICS))
    by_bag = []
    for path in data.bag_paths:
        found = {}
        for frame in bag.iter_frames(path, bag.PREDICTION_TOPICS):
            arrays = {kind: frame.tensors[topic] for kind, topic in topics.items()}
            found[frame.stamp_ns] = check_geometry(arrays, n_modes, frame.stamp_ns, topics)
        by_bag.append(found)
    frames = []
    for b, stamp in zip(data.bag_index, data.stamp_ns):
        frame = by_bag[b].get(int(stamp))
        if frame is None:
            raise bag.BagError(f'{data.bag_paths[b]}: the frame at stamp {int(stamp)} has no '
                               f'planner outputs ({", ".join(bag.PREDICTION_TOPICS)}); the '
                               'fused monitor needs them for every frame')
        frames.append(frame)
    return frames


def _padded(frames):
    """Return float64 tensors of Geometry frames padded to their largest N_a (at least 1)."""
    n_modes = max((g.trajectories.shape[1] for g in frames), default=1) or 1
    n_steps = frames[0].plan_waypoints.shape[0]
    a_max = max(1, max(g.boxes.shape[0] for g in frames))
    b = len(frames)
    trajectories = np.zeros((b, a_max, n_modes, n_steps, 2))
    scores = np.zeros((b, a_max, n_modes))
    boxes = np.zeros((b, a_max, 5))
    valid = np.zeros((b, a_max), bool)
    for i, g in enumerate(frames):
        n = g.boxes.shape[0]
        if n:
            trajectories[i, :n] = g.trajectories
            scores[i, :n] = g.mode_scores
            boxes[i, :n] = g.boxes
            valid[i, :n] = True
    plans = np.stack([g.plan_waypoints for g in frames]).astype(np.float64)
    return tuple(torch.from_numpy(x) for x in (plans, trajectories, scores, boxes, valid))


def geometric_scores(frames, sigma0, chunk=1024):
    """Return (F, 3) RBD over every mode, RBD over the top mode and GMM of Geometry frames."""
    parts = []
    with torch.no_grad():
        for start in range(0, len(frames), chunk):
            plans, trajectories, scores, boxes, valid = _padded(frames[start:start + chunk])
            parts.append(torch.stack([
                geometry.rbd_loss(plans, trajectories, scores, boxes, valid, 'all'),
                geometry.rbd_loss(plans, trajectories, scores, boxes, valid, 'top'),
                geometry.gmm_probability(plans, trajectories, scores, valid, sigma0)],
                dim=1).numpy())
    return np.concatenate(parts) if parts else np.zeros((0, 3))


def _logit(p):
    p = np.clip(np.asarray(p, np.float64), PROBABILITY_EPS, 1 - PROBABILITY_EPS)
    return np.log(p) - np.log1p(-p)


def features(token_risk, scores):
    """Return (F, 4) FEATURES of token risks (F,) and geometric scores (F, 3), unscaled."""
    scores = np.asarray(scores, np.float64).reshape(-1, 3)
    return np.stack([_logit(token_risk), np.log1p(np.maximum(scores[:, 0], 0.0)),
                     np.log1p(np.maximum(scores[:, 1], 0.0)), _logit(scores[:, 2])], axis=1)


def fit_logistic(x, y, l2=1e-2, iterations=50):
    """Return (weights (K,), bias) of an L2-regularised logistic regression (Newton's method).

    Minimises the mean log loss plus l2 / 2 |w|^2 (the bias unpenalised).
    """
    x = np.asarray(x, np.float64)
    y = np.asarray(y, np.float64)
    n, k = x.shape
    design = np.hstack([x, np.ones((n, 1))])
    theta = np.zeros(k + 1)
    penalty = np.full(k + 1, l2)
    penalty[k] = 0.0
    for _ in range(iterations):
        p = 0.5 * (1 + np.tanh(0.5 * (design @ theta)))
        grad = design.T @ (p - y) / n + penalty * theta
        hessian = (design * (p * (1 - p))[:, None]).T @ design / n + np.diag(penalty)
        step = np.linalg.solve(hessian + 1e-12 * np.eye(k + 1), grad)
        theta -= step
        if np.abs(step).max() < 1e-10:
            break
    return theta[:k], float(theta[k])


@dataclass
class Fusion:
    """A fitted fusion: standardisation, logistic weights, GMM's sigma0, its threshold."""

    weights: list
    bias: float
    mean: list
    std: list
    sigma0: float
    threshold: float
    l2: float = 1e-2
    features: tuple = FEATURES
    validation: dict = field(default_factory=dict)  # val AP of each input and of the fusion

    def risk(self, token_risk, scores):
        """Return (F,) fused collision probabilities of token risks and geometric scores."""
        z = (features(token_risk, scores) - self.mean) / self.std
        return 0.5 * (1 + np.tanh(0.5 * (z @ np.asarray(self.weights) + self.bias)))

    def score(self, token_risk, frames):
        """Return (F,) fused risks of token risks and Geometry frames."""
        return self.risk(token_risk, geometric_scores(list(frames), self.sigma0))

    def to_dict(self):
        """Return the record as JSON-safe types."""
        d = asdict(self)
        d['features'] = list(self.features)
        return d

    @classmethod
    def from_dict(cls, data):
        """Return the Fusion of a record; ValueError if it is malformed."""
        try:
            fusion = cls(**{**data, 'features': tuple(data['features'])})
        except (KeyError, TypeError) as err:
            raise ValueError(f'malformed fusion record ({err})') from None
        if fusion.features != FEATURES or len(fusion.weights) != len(FEATURES):
            raise ValueError(f'fusion record over features {fusion.features}, this version '
                             f'reads {FEATURES}')
        return fusion


def fit_stacker(token_risk, scores, labels, sigma0, l2=1e-2):
    """Return the Fusion of token risks (F,) and geometric scores (F, 3) on validation labels.

    The logistic model on the standardised features and its max-F1 threshold; `sigma0` is the
    GMM's the scores were computed with.
    """
    labels = np.asarray(labels, bool)
    if not labels.any() or labels.all():
        raise ValueError('fusion needs validation frames of both classes')
    x = features(token_risk, scores)
    mean, std = x.mean(0), np.maximum(x.std(0), 1e-9)
    weights, bias = fit_logistic((x - mean) / std, labels, l2)
    fusion = Fusion(weights.tolist(), bias, mean.tolist(), std.tolist(), float(sigma0), 0.5, l2)
    fused = fusion.risk(token_risk, scores)
    fusion.threshold = float(thresholds.max_f1_threshold(labels, fused))
    fusion.validation = {
        'ap_tokens': metrics.average_precision(labels, token_risk),
        'ap_rbd_all': metrics.average_precision(labels, scores[:, 0]),
        'ap_rbd_top': metrics.average_precision(labels, scores[:, 1]),
        'ap_gmm': metrics.average_precision(labels, scores[:, 2]),
        'ap_fused': metrics.average_precision(labels, fused)}
    return fusion


def cross_validated_ap(token_risk, scores, labels, groups, sigma0, l2=1e-2, folds=CV_FOLDS):
    """Return the AP of the stacker's out-of-fold risks, folds by group (sequence); or None.

    Each fold's frames are scored by a stacker fitted on the other folds, so the figure can be
    set beside the tokens' own validation AP to choose between the two monitors on validation
    (the stacker's in-sample AP would favour it). None when a fold's complement lacks a class.
    """
    labels = np.asarray(labels, bool)
    token_risk = np.asarray(token_risk, np.float64)
    unique = np.unique(np.asarray(groups))
    fold_of = dict(zip(unique, np.random.default_rng(0).permutation(unique.size) % folds))
    fold = np.array([fold_of[g] for g in groups])
    out = np.empty(labels.size)
    for k in range(folds):
        held = fold == k
        if not held.any():
            continue
        rest = ~held
        if labels[rest].all() or not labels[rest].any():
            return None
        stacker = fit_stacker(token_risk[rest], scores[rest], labels[rest], sigma0, l2)
        out[held] = stacker.risk(token_risk[held], scores[held])
    return metrics.average_precision(labels, out)


def fit_fusion(token_risk, frames, labels, sigma0_grid=SIGMA0_GRID, l2=1e-2, groups=None):
    """Return the Fusion fitted on validation: sigma0 by GMM's AP, then the stacker.

    token_risk (F,) the monitor's risks, frames F Geometry, labels (F,) bool. groups (F,):
    the frames' sequences; given, the record's validation also holds the stacker's
    cross-validated AP ('ap_fused_cv', cross_validated_ap).
    """
    labels = np.asarray(labels, bool)
    if not labels.any() or labels.all():
        raise ValueError('fusion needs validation frames of both classes')
    frames = list(frames)
    by_sigma = {s: geometric_scores(frames, s) for s in sigma0_grid}
    gmm_ap = {s: metrics.average_precision(labels, v[:, 2]) for s, v in by_sigma.items()}
    sigma0 = max(gmm_ap, key=gmm_ap.get)
    fusion = fit_stacker(token_risk, by_sigma[sigma0], labels, sigma0, l2)
    if groups is not None:
        fusion.validation['ap_fused_cv'] = cross_validated_ap(
            token_risk, by_sigma[sigma0], labels, groups, sigma0, l2)
    return fusion


def beats_tokens(fusion):
    """Return whether a fusion's cross-validated validation AP is above the tokens' alone."""
    cv = fusion.validation.get('ap_fused_cv')
    return cv is not None and cv > fusion.validation['ap_tokens']
