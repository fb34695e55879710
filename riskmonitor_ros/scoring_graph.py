"""A checkpoint's whole scoring function as one module: what torch runs and ONNX exports.

ScoringGraph takes one batch of frames without a member axis and returns the calibrated risks:

    inputs   plan_token (B, d), motion_tokens (B, N_a, N_m, d), agent_mask (B, N_a) bool
    outputs  risk (B,), member_risk (E, B), horizon_risk (B, H), member_horizon_risk (E, B, H)

every output float32, N_a >= 0 (a frame with no agent attends to the learned null agent). It is
model.predict_all with the calibration's constants held as buffers, made once at load: no
tensor is built from Python lists per call, and the graph has no data-dependent control flow,
so torch.onnx.export traces it with a dynamic batch and agent count (onnx_model.py). The
isotonic map is written as a sum of clamped segments, which equals the interpolation
(calibration._interp_torch) on its strictly increasing knots and needs no searchsorted.
No ROS.
"""
import torch
from torch import nn

from riskmonitor_ros.calibration import EPS
from riskmonitor_ros.inference import inference_model

OUTPUTS = ('risk', 'member_risk', 'horizon_risk', 'member_horizon_risk')
INPUTS = ('plan_token', 'motion_tokens', 'agent_mask')


class ScoringGraph(nn.Module):
    """Folded members, prior shifts, the monotone map and the horizons' share, in one forward."""

    def __init__(self, model, precision='fp32'):
        """model: a trained RiskMonitor or LP-FCN with its `calibration` (or None)."""
        super().__init__()
        calibration = getattr(model, 'calibration', None)
        self.model = inference_model(model, precision)
        self.model.calibration = None  # applied here, from buffers
        self.cfg = self.model.cfg
        self.dtype = next(self.model.parameters()).dtype
        e, n_horizons = self.cfg.n_members, len(self.cfg.horizon_steps)
        self.kind = 'sigmoid' if calibration is None else calibration.kind
        member_shift = torch.zeros(e)
        horizon_shift = torch.zeros(e, n_horizons)
        knots_x = knots_y = torch.zeros(0)
        a = b = 0.0
        if calibration is not None:
            member_shift = torch.tensor(calibration.member_shift, dtype=torch.float32)
            if n_horizons:
                horizon_shift = torch.tensor(calibration.horizon_shift, dtype=torch.float32)
            if self.kind in ('temperature', 'platt'):
                a, b = calibration.params['a'], calibration.params.get('b', 0.0)
            elif self.kind == 'isotonic':
                knots_x = torch.tensor(calibration.params['x'], dtype=torch.float32)
                knots_y = torch.tensor(calibration.params['y'], dtype=torch.float32)
        self.register_buffer('member_shift', member_shift.view(e, 1))
        self.register_buffer('horizon_shift', horizon_shift.view(e, 1, n_horizons))
        self.register_buffer('map_ab', torch.tensor([a, b], dtype=torch.float32))
        # Isotonic: f(p) = y_0 + sum_k slope_k (clamp(p, x_k, x_k+1) - x_k), k over segments.
        self.register_buffer('knots_lo', knots_x[:-1])
        self.register_buffer('knots_hi', knots_x[1:])
        self.register_buffer('knot_y0', knots_y[:1])
        self.register_buffer('slopes', (knots_y[1:] - knots_y[:-1])
                             / (knots_x[1:] - knots_x[:-1]).clamp_min(1e-12))
        self.eval()

    def _map(self, p):
        if self.kind in ('sigmoid', 'identity'):
            return p
        if self.kind in ('temperature', 'platt'):
            q = p.clamp(EPS, 1 - EPS)
            return torch.sigmoid(self.map_ab[0] * (torch.log(q) - torch.log1p(-q))
                                 + self.map_ab[1])
        if self.knots_lo.numel() == 0:  # one knot: a constant
            return self.knot_y0.expand_as(p)
        segments = torch.minimum(torch.maximum(p.unsqueeze(-1), self.knots_lo), self.knots_hi)
        return self.knot_y0 + ((segments - self.knots_lo) * self.slopes).sum(-1)

    def forward(self, plan_token, motion_tokens, agent_mask):
        """Return (risk, member_risk, horizon_risk, member_horizon_risk); module docstring."""
        e = self.cfg.n_members
        plan = plan_token.to(self.dtype).expand(e, *plan_token.shape)
        motion = motion_tokens.to(self.dtype).expand(e, *motion_tokens.shape)
        mask = agent_mask.expand(e, *agent_mask.shape)
        logits, horizon_logits = self.model.forward_all(plan, motion, mask)
        members = torch.sigmoid(logits.float() + self.member_shift)  # (E, B)
        shifted = members.mean(0)
        risk, member_risk = self._map(shifted), self._map(members)
        horizons = torch.sigmoid(horizon_logits.float() + self.horizon_shift)  # (E, B, H)
        if self.kind == 'sigmoid':  # uncalibrated: the members' sigmoids and their mean
            return risk, member_risk, horizons.mean(0), horizons
        return (risk, member_risk, _follow(horizons.mean(0), shifted, risk),
                _follow(horizons, members, member_risk))


def _follow(horizons, shifted, calibrated):
    # calibration._follow without cummin (which ONNX lacks): a running minimum from the plan
    # down over the few horizons, one step at a time.
    ratio = calibrated / shifted.clamp_min(torch.finfo(torch.float32).tiny)
    scaled = horizons * ratio.unsqueeze(-1)
    out, bound = [], calibrated
    for k in range(scaled.shape[-1] - 1, -1, -1):
        bound = torch.minimum(scaled[..., k], bound)
        out.append(bound)
    if not out:
        return scaled
    return torch.stack(out[::-1], dim=-1)
