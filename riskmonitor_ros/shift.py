"""A shift score: how far a frame's tokens lie from the frames the monitor was trained on.

A frame is summarised by its plan token and the mean of its motion tokens (zeros without
agents), (2d,). On the training frames we keep their mean, the top K principal directions and
their variances; a frame's score is its squared Mahalanobis distance in those directions plus its
squared residual off them (relative to the training residual), divided by K + 1, so that a
training-like frame scores about 1. The warning level is a high quantile of the validation
frames' scores. The members' disagreement (spread of the member risks) is the other signal;
`bench paper` measures which of the two separates unseen scene kinds. No ROS.
"""
from dataclasses import dataclass

import numpy as np
import torch

K = 16  # principal directions kept: the planner's tokens are highly correlated
WARN_QUANTILE = 0.99  # of the validation frames' scores: 1 % of in-distribution frames warn
TENSORS = ('mean', 'components', 'variances', 'residual')  # stored as 'shift.<name>'


def motion_means(dataset, index=None):
    """Return the mean motion token of each frame (F, d), float32 (zeros without agents)."""
    index = np.arange(len(dataset)) if index is None else np.asarray(index)
    motion = dataset.motion_tokens
    if motion.dtype == np.int16:  # bfloat16 bits
        motion = (motion.astype(np.uint16).astype(np.uint32) << 16).view(np.float32)
    per_agent = motion.mean(axis=1)  # (agents, d)
    out = np.zeros((index.size, dataset.d), np.float32)
    for row, i in enumerate(index):
        start, end = dataset.offsets[i], dataset.offsets[i + 1]
        if end > start:
            out[row] = per_agent[start:end].mean(axis=0)
    return out


def frame_features(dataset, index=None):
    """Return the shift features (F, 2d) of a dataset's frames."""
    index = np.arange(len(dataset)) if index is None else np.asarray(index)
    return np.concatenate([dataset.plan_token[index].astype(np.float32),
                           motion_means(dataset, index)], axis=1)


@dataclass
class ShiftModel:
    """The training frames' token statistics and the warning level of the score."""

    mean: np.ndarray  # (2d,)
    components: np.ndarray  # (K, 2d), orthonormal rows
    variances: np.ndarray  # (K,)
    residual: float  # mean squared residual of the training frames off the K directions
    threshold: float = float('inf')  # scores over this warn

    def score(self, features):
        """Return the shift score of features (..., 2d) (numpy, float64)."""
        centred = np.asarray(features, np.float64) - self.mean
        proj = centred @ self.components.T  # (..., K)
        residual = np.sum(centred ** 2, axis=-1) - np.sum(proj ** 2, axis=-1)
        return ((np.sum(proj ** 2 / self.variances, axis=-1)
                 + np.maximum(residual, 0.0) / self.residual) / (self.components.shape[0] + 1))

    def score_frame(self, plan_token, motion_tokens):
        """Return the score of one frame: plan (d,), motion (N_a, N_m, d)."""
        motion = np.asarray(motion_tokens, np.float32)
        mean = (motion.reshape(-1, motion.shape[-1]).mean(axis=0) if motion.size
                else np.zeros(np.asarray(plan_token).shape[-1], np.float32))
        return float(self.score(np.concatenate([np.ravel(plan_token), mean])))

    def tensors(self):
        """Return the statistics as float64 tensors named shift.<name> (checkpoint).

        float64: the residual is a difference of two near sums, which float32 would cancel.
        """
        values = {'mean': self.mean, 'components': self.components,
                  'variances': self.variances, 'residual': np.array([self.residual])}
        return {f'shift.{k}': torch.as_tensor(np.asarray(values[k], np.float64))
                for k in TENSORS}

    @classmethod
    def from_tensors(cls, tensors, threshold):
        """Rebuild a ShiftModel from tensors() and the stored threshold."""
        values = {k: tensors[f'shift.{k}'].double().numpy() for k in TENSORS}
        return cls(values['mean'], values['components'], values['variances'],
                   float(values['residual'][0]), float(threshold))


def fit_shift(train_features, val_features=None, k=K, quantile=WARN_QUANTILE):
    """Fit the statistics on training features (F, 2d); the threshold on validation's."""
    x = np.asarray(train_features, np.float64)
    if x.shape[0] < 2:
        raise ValueError('the shift score needs at least 2 training frames')
    mean = x.mean(axis=0)
    centred = x - mean
    _, singular, vt = np.linalg.svd(centred, full_matrices=False)
    k = min(k, vt.shape[0])
    variances = np.maximum(singular[:k] ** 2 / (x.shape[0] - 1), 1e-12)
    proj = centred @ vt[:k].T
    residual = float(np.mean(np.sum(centred ** 2, axis=1) - np.sum(proj ** 2, axis=1)))
    # A floor for the residual: features with (nearly) no variance off the K directions.
    floor = 1e-6 * float(np.sum(singular ** 2) / (x.shape[0] - 1)) + 1e-12
    model = ShiftModel(mean, vt[:k], variances, max(residual, floor))
    reference = x if val_features is None or len(val_features) == 0 else val_features
    model.threshold = float(np.quantile(model.score(reference), quantile))
    return model
