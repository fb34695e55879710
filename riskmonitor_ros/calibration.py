"""Calibration: the ensemble's risk as a probability of collision, fitted on validation frames.

The members train on undersampled subsets with a class-balancing focal weight, so their raw
outputs answer "how likely is a collision if collisions were as common as safe frames". Two
steps turn that into P(collision) on the data's own base rate:
1. prior shift, per member: a member trained with positive share pi_e and focal weight alpha_e
   behaves as if the log-odds of a collision were logit(pi_e) + logit(alpha_e); adding
   logit(pi) - logit(pi_e) - logit(alpha_e), with pi the training split's positive share, moves
   it to the true prior (Elkan 2001; Saerens et al. 2002);
2. a monotone map of the members' mean, chosen on validation by cross-validated Brier score
   among identity, temperature (Guo et al. 2017), Platt scaling and isotonic regression.
Member risks go through the same two steps, so they stay comparable with the ensemble's.
Time-to-collision horizons get a prior shift of their own and follow the risk's map in
proportion (Calibration.apply_all).
No ROS; torch only to apply it inside the model's forward pass.
"""
from dataclasses import asdict, dataclass, field

import numpy as np
import torch

MAPS = ('identity', 'temperature', 'platt', 'isotonic')
EPS = 1e-6  # probabilities are clipped to [EPS, 1 - EPS] before a logit
FOLDS = 5  # cross-validation folds on validation frames, by sequence where known


def logit(p):
    """Return log(p / (1 - p)) of probabilities clipped to [EPS, 1 - EPS]."""
    p = np.clip(np.asarray(p, np.float64), EPS, 1 - EPS)
    return np.log(p) - np.log1p(-p)


def sigmoid(z):
    """Return 1 / (1 + exp(-z)), numerically safe."""
    return 0.5 * (1.0 + np.tanh(0.5 * np.asarray(z, np.float64)))


@dataclass
class Calibration:
    """A fitted calibration: per-member prior shifts, then one monotone map of the mean risk."""

    member_shift: list  # log-odds added to each member's logit (the prior shift)
    kind: str = 'identity'  # one of MAPS
    params: dict = field(default_factory=dict)  # a, b (temperature / Platt), x, y (isotonic)
    selection: dict = field(default_factory=dict)  # map -> cross-validated Brier on val
    horizon_shift: list | None = None  # (E, H) the horizons' prior shifts; None: no horizons

    def __post_init__(self):
        if self.kind not in MAPS:
            raise ValueError(f'calibration map must be one of {MAPS}, got {self.kind!r}')

    def to_dict(self):
        """Return the calibration as a JSON-ready dict."""
        data = asdict(self)
        if self.horizon_shift is None:  # recorded as before horizons, for older readers
            del data['horizon_shift']
        return data

    @classmethod
    def from_dict(cls, data):
        """Rebuild a Calibration from to_dict's output."""
        return cls(**data)

    def map_numpy(self, p):
        """Return the monotone map of probabilities p (numpy), after the prior shift."""
        return _apply_map(self.kind, self.params, np.asarray(p, np.float64))

    def apply(self, logits):
        """Return (risk (B,), member risks (E, B)) of member logits (E, B), calibrated (torch)."""
        members = self._shifted(logits)  # (E, B), on the true prior
        return self._map_torch(members.mean(dim=0)), self._map_torch(members)

    def apply_all(self, logits, horizon_logits):
        """Return apply's (risk (B,), member risks (E, B)) and the horizons' (B, H), (E, B, H).

        A horizon's labels have their own base rate in the members' subsets, so its logits get
        their own prior shift (horizon_shift, from calibration.prior_shift on its class counts
        and focal alphas). The monotone map was fitted to the risk's labels; the horizons keep
        the share of the risk the model gives them, P(within k) / P(collision) after the prior
        shifts, times the calibrated risk. So a horizon of the whole plan is the calibrated
        risk, and no horizon exceeds it. A running minimum from the plan down keeps them
        monotone also where a fixed focal alpha orders the shifts otherwise.
        """
        members = self._shifted(logits)
        risk, member_risk = self._map_torch(members.mean(dim=0)), self._map_torch(members)
        e, b, h = horizon_logits.shape
        if h == 0:
            return risk, member_risk, risk.new_zeros(b, 0), risk.new_zeros(e, b, 0)
        if self.horizon_shift is None:
            raise ValueError('this calibration has no horizon shifts: it was fitted for a model '
                             'without horizons')
        if np.shape(self.horizon_shift) != (e, h):
            raise ValueError(f'the calibration has horizon shifts for '
                             f'{" x ".join(map(str, np.shape(self.horizon_shift)))} members x '
                             f'horizons, the model {e} x {h}')
        horizons = self._shifted(horizon_logits, self.horizon_shift)  # (E, B, H)
        return (risk, member_risk, _follow(horizons.mean(dim=0), members.mean(dim=0), risk),
                _follow(horizons, members, member_risk))

    def _shifted(self, logits, shift=None):
        # sigmoid(logits + prior shift) of (E, B) or (E, B, H) logits, shifts (E,) or (E, H)
        shift = torch.as_tensor(self.member_shift if shift is None else shift,
                                dtype=torch.float32, device=logits.device)
        return torch.sigmoid(logits.float() + shift.view(shift.shape[0], 1, *shift.shape[1:]))

    def _map_torch(self, p):
        if self.kind == 'identity':
            return p
        if self.kind in ('temperature', 'platt'):
            z = torch.logit(p.clamp(EPS, 1 - EPS))
            return torch.sigmoid(self.params['a'] * z + self.params.get('b', 0.0))
        x = torch.as_tensor(self.params['x'], dtype=torch.float32, device=p.device)
        y = torch.as_tensor(self.params['y'], dtype=torch.float32, device=p.device)
        return _interp_torch(p, x, y)


def _follow(horizons, shifted, calibrated):
    """Return horizon risks (..., H) times calibrated / shifted (...), monotone, at most it."""
    ratio = calibrated / shifted.clamp_min(torch.finfo(shifted.dtype).tiny)
    risks = torch.cat([horizons * ratio.unsqueeze(-1), calibrated.unsqueeze(-1)], dim=-1)
    return risks.flip(-1).cummin(dim=-1).values.flip(-1)[..., :-1]


def _interp_torch(p, x, y):
    """Piecewise-linear interpolation of p on the knots (x, y), constant outside them."""
    flat = p.reshape(-1).clamp(x[0], x[-1])
    right = torch.searchsorted(x, flat, right=True).clamp(1, x.numel() - 1)
    x0, x1, y0, y1 = x[right - 1], x[right], y[right - 1], y[right]
    span = (x1 - x0).clamp_min(1e-12)
    return (y0 + (flat - x0) / span * (y1 - y0)).reshape(p.shape)


def _apply_map(kind, params, p):
    if kind == 'identity':
        return p
    if kind in ('temperature', 'platt'):
        return sigmoid(params['a'] * logit(p) + params.get('b', 0.0))
    return np.interp(p, params['x'], params['y'])


def prior_shift(n_positive, n_negative, subset_sizes, focal_alpha):
    """Return each member's log-odds shift to the training split's prior (module docstring)."""
    prior = logit(n_positive / (n_positive + n_negative))
    shifts = []
    for size, alpha in zip(subset_sizes, focal_alpha):
        subset_share = n_positive / size
        shifts.append(float(prior - logit(subset_share) - logit(alpha)))
    return shifts


def fit_logistic(z, labels, fit_bias):
    """Return (a, b) minimising the log loss of sigmoid(a z + b) (Newton's method)."""
    z, y = np.asarray(z, np.float64), np.asarray(labels, np.float64)
    a, b = 1.0, 0.0
    for _ in range(100):
        p = sigmoid(a * z + b)
        w = np.maximum(p * (1 - p), 1e-12)
        grad = np.array([np.sum((p - y) * z), np.sum(p - y)])
        hess = np.array([[np.sum(w * z * z), np.sum(w * z)], [np.sum(w * z), np.sum(w)]])
        if not fit_bias:
            step = np.array([grad[0] / max(hess[0, 0], 1e-12), 0.0])
        else:
            step = np.linalg.solve(hess + 1e-9 * np.eye(2), grad)
        a, b = a - step[0], b - step[1]
        if np.max(np.abs(step)) < 1e-10:
            break
    return float(a), float(b)


def isotonic(x, labels):
    """Return knots (x, y) of the least-squares non-decreasing fit of labels on x (PAV).

    The knots are the pooled blocks' mean x and value.
    """
    order = np.argsort(x, kind='stable')
    xs, ys = np.asarray(x, np.float64)[order], np.asarray(labels, np.float64)[order]
    values, weights, counts = [], [], []  # pooled blocks
    for value in ys:
        values.append(value)
        weights.append(1.0)
        counts.append(1)
        while len(values) > 1 and values[-2] >= values[-1]:  # ties pool too
            w = weights[-2] + weights[-1]
            values[-2] = (values[-2] * weights[-2] + values[-1] * weights[-1]) / w
            weights[-2], counts[-2] = w, counts[-2] + counts[-1]
            del values[-1], weights[-1], counts[-1]
    # One knot at the mean x of every block: interpolating between them is strictly increasing
    # (pooled block values are), so the map keeps the risks' order, and AUROC with it, except
    # beyond the first and last knot, where it is flat.
    ends = np.cumsum(counts)
    kx = np.array([xs[e - c:e].mean() for e, c in zip(ends, counts)])
    kx, first = np.unique(kx, return_index=True)  # equal x: keep one knot
    return kx.tolist(), np.asarray(values)[first].tolist()


def fit_map(kind, p, labels):
    """Return the params of one monotone map fitted to probabilities p and labels."""
    if kind == 'identity':
        return {}
    if kind in ('temperature', 'platt'):
        a, b = fit_logistic(logit(p), labels, fit_bias=kind == 'platt')
        return {'a': a, 'b': b}
    x, y = isotonic(p, labels)
    return {'x': x, 'y': y}


def _folds(n, groups, rng):
    """Return a fold id per frame: whole groups (sequences) per fold where given."""
    if groups is None:
        return rng.permutation(n) % FOLDS
    unique = np.unique(groups)
    fold_of = dict(zip(unique, rng.permutation(unique.size) % FOLDS))
    return np.array([fold_of[g] for g in groups])


def fit_calibration(member_risks, labels, member_shift, groups=None, seed=0):
    """Fit the monotone map on validation member risks (E, F) after the prior shift.

    Each map is scored by out-of-fold Brier score (FOLDS folds of whole sequences, `groups`);
    the best is refitted on all frames. Without both classes, the map is the identity.
    """
    labels = np.asarray(labels, bool)
    shifted = sigmoid(logit(member_risks) + np.asarray(member_shift)[:, None])
    p = shifted.mean(axis=0)
    if labels.size == 0 or labels.all() or not labels.any():
        return Calibration(list(member_shift), 'identity')
    folds = _folds(labels.size, groups, np.random.default_rng(seed))
    scores = {}
    for kind in MAPS:
        out = np.empty_like(p)
        for k in range(FOLDS):
            test = folds == k
            train = ~test
            if not test.any():
                continue
            if labels[train].all() or not labels[train].any():
                out[test] = p[test]
                continue
            out[test] = _apply_map(kind, fit_map(kind, p[train], labels[train]), p[test])
        scores[kind] = float(np.mean((out - labels) ** 2))
    best = min(MAPS, key=lambda k: (round(scores[k], 12), MAPS.index(k)))
    return Calibration(list(member_shift), best, fit_map(best, p, labels), scores)
