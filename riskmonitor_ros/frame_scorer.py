"""Score one planner frame with a checkpoint's ensemble: all members in one batched pass.

In bf16 the weights are cast once at load (inference.inference_model), not per call as autocast
does: for a single frame autocast's weight casts cost more than its faster GEMMs save
(docs/performance.md has the figures).
"""
from pathlib import Path

import numpy as np
import torch

from riskmonitor_ros.checkpoint import load_checkpoint
from riskmonitor_ros.inference import dtype_of, inference_model, PRECISIONS, resolve_precision
from riskmonitor_ros.model import predict_all, predict_risk

WARM_AGENTS = 64  # agent counts warmed up at load, so that the first real frames are fast


class RiskScorer:
    """A loaded ensemble that turns (plan token, motion tokens) into risks."""

    def __init__(self, checkpoint_path, device='cpu', threads=0, precision='auto'):
        """precision: 'bf16', 'fp32' or 'auto' (bf16 where the device computes it natively)."""
        if precision not in PRECISIONS:
            raise ValueError(f'precision must be one of {PRECISIONS}, got {precision!r}')
        if threads:
            torch.set_num_threads(int(threads))
        model, self.record = load_checkpoint(checkpoint_path, device)
        self.device = device
        self.precision = resolve_precision(precision, device)
        self._dtype = dtype_of(self.precision)
        self.model = inference_model(model, self.precision)
        self.path = Path(checkpoint_path)
        # torch initialises lazily, and in bf16 oneDNN builds its kernels for every new agent
        # count (a few ms more at its first frame): one pass per count up to WARM_AGENTS now
        # keeps the first real frames fast. Larger counts pay that once, at their first frame.
        for n_agents in (*range(WARM_AGENTS + 1), 8):
            self.score(np.zeros(self.d, np.float32),
                       np.zeros((n_agents, self.n_modes, self.d), np.float32))

    def shift_score(self, plan_token, motion_tokens):
        """Return the frame's shift score (shift.py), or None for a checkpoint without one."""
        shift = self.record.shift
        return None if shift is None else shift.score_frame(plan_token, motion_tokens)

    def is_shifted(self, score):
        """Return whether a shift score is over the checkpoint's warning level."""
        return score is not None and score > self.record.shift.threshold

    @property
    def horizons_s(self):
        """Return the time-to-collision horizons in seconds (empty: a model without them)."""
        return tuple(self.model.cfg.horizon_s)

    @property
    def d(self):
        """Return the token width the checkpoint was trained on."""
        return self.model.cfg.d

    @property
    def n_modes(self):
        """Return N_m."""
        return self.model.cfg.n_modes

    @property
    def n_members(self):
        """Return the ensemble size."""
        return self.model.cfg.n_members

    def _inputs(self, plan_token, motion_tokens):
        plan = torch.as_tensor(plan_token, device=self.device).view(1, self.d)
        motion = torch.as_tensor(motion_tokens, device=self.device).unsqueeze(0)
        mask = torch.ones(motion.shape[:2], dtype=torch.bool, device=self.device)
        return plan.to(self._dtype), motion.to(self._dtype), mask

    def score(self, plan_token, motion_tokens):
        """Return (ensemble risk, member risks (E,)) for plan (d,) and motion (N_a, N_m, d)."""
        with torch.inference_mode():
            risk, members = predict_risk(self.model, *self._inputs(plan_token, motion_tokens))
        return float(risk[0]), members[:, 0].cpu().numpy().astype(np.float64)

    def score_all(self, plan_token, motion_tokens):
        """Return (risk, member risks (E,), horizon risks (H,)) of one frame in one pass.

        The horizon risks are P(collision within each of horizons_s); H is 0 without them.
        """
        if not self.horizons_s:
            risk, members = self.score(plan_token, motion_tokens)
            return risk, members, np.zeros(0)
        with torch.inference_mode():
            out = predict_all(self.model, *self._inputs(plan_token, motion_tokens))
        return (float(out.risk[0]), out.member_risk[:, 0].cpu().numpy().astype(np.float64),
                out.horizon_risk[0].cpu().numpy().astype(np.float64))
