"""RiskMonitor and LP-FCN as bagged ensembles whose members run in one batched pass.

Every weight carries a leading member axis E, so the N members of the bagging ensemble are
trained together (each on its own subset) and evaluated together with batched matmuls instead of
a Python loop over members. Shapes: E members, B frames, A agents (padded), N_m modes, d width.
"""
from dataclasses import asdict, dataclass, fields
import math
from numbers import Integral
from typing import NamedTuple

import torch
from torch import nn
import torch.nn.functional as F

from riskmonitor_ros.imbalance import mix

MODEL_KINDS = ('riskmonitor', 'lpfcn')
# What a RiskMonitor reads (the paper's feature ablation): both token kinds, the plan token
# alone (it then attends to the "no agent" key only) or the motion tokens alone (a learned
# query takes the plan token's place).
INPUTS = ('plan+motion', 'plan', 'motion')
# A member-broadcast input (predict_risk's shared tokens) of at least this many rows takes one
# GEMM per member: bmm would first copy it E times, which at scoring batch sizes costs more than
# the GEMMs (bf16 especially), while at the node's single frame E small GEMMs cost more than bmm.
SHARED_GEMM_ROWS = 1024
# The config fields of the time-to-collision horizons. A config without horizons is recorded
# without them, as before they existed, so that older readers still load its checkpoints.
HORIZON_FIELDS = ('horizon_steps', 'step_s', 'plan_steps')


@dataclass
class ModelConfig:
    """Architecture of one ensemble; stored in every checkpoint."""

    model: str = 'riskmonitor'  # 'riskmonitor' (plan + motion tokens) or 'lpfcn' (plan only)
    d: int = 256  # token width of UniAD and VAD
    n_modes: int = 6  # N_m, motion modes per agent in UniAD and VAD
    n_members: int = 4  # bagging ensemble size; 4 was best on nuScenes (paper, Tab. bagging)
    n_layers: int = 1  # cross-attention decoder layers; more layers hurt in the paper
    n_heads: int = 8  # d / n_heads = 32 per head, the usual transformer ratio
    ffn_dim: int = 512  # decoder feed-forward width, 2 d
    hidden_dim: int = 256  # width of the MLP fuser, the risk head and LP-FCN's hidden layer
    dropout: float = 0.1  # the planners' own dropout rate (paper, appendix A.1)
    inputs: str = 'plan+motion'  # RiskMonitor only: which tokens it reads, one of INPUTS
    # Time-to-collision horizons, in plan steps: beside the risk, P(collision within k steps)
    # for each k, e.g. (2, 4, 6). Empty: no horizons, the model of the paper.
    horizon_steps: tuple = ()
    step_s: float = 0.5  # seconds between plan steps: UniAD's and VAD's plans are at 2 Hz
    plan_steps: int = 6  # N_T, steps of the plan the risk covers: 3 s, UniAD's and VAD's

    def __post_init__(self):
        if self.model not in MODEL_KINDS:
            raise ValueError(f'model must be one of {MODEL_KINDS}, got {self.model!r}')
        if self.inputs not in INPUTS:
            raise ValueError(f'inputs must be one of {INPUTS}, got {self.inputs!r}')
        if self.model == 'lpfcn' and self.inputs != 'plan+motion':
            raise ValueError('inputs selects the tokens of a riskmonitor model; lpfcn reads '
                             'the plan token by construction')
        for name in ('d', 'n_modes', 'n_members', 'n_layers', 'n_heads', 'ffn_dim',
                     'hidden_dim'):
            if not isinstance(getattr(self, name), int) or getattr(self, name) < 1:
                raise ValueError(f'{name} must be a positive integer, got {getattr(self, name)}')
        if self.d % self.n_heads:
            raise ValueError(f'd ({self.d}) must be divisible by n_heads ({self.n_heads})')
        if not 0.0 <= self.dropout < 1.0:
            raise ValueError(f'dropout must be in [0, 1), got {self.dropout}')
        if not isinstance(self.plan_steps, int) or self.plan_steps < 1:
            raise ValueError(f'plan_steps must be a positive integer, got {self.plan_steps}')
        check_horizon_steps(self.horizon_steps, self.plan_steps)
        self.horizon_steps = tuple(map(int, self.horizon_steps))  # a list, read from JSON
        if not self.step_s > 0:
            raise ValueError(f'step_s must be positive, got {self.step_s}')

    @property
    def horizon_s(self):
        """Return the horizons in seconds."""
        return tuple(k * self.step_s for k in self.horizon_steps)

    @property
    def n_horizon_outputs(self):
        """Return how many horizons have an output of their own: those shorter than the plan."""
        return sum(k < self.plan_steps for k in self.horizon_steps)

    def to_dict(self):
        """Return the config as a JSON-ready dict."""
        values = asdict(self)
        if self.horizon_steps:
            values['horizon_steps'] = list(self.horizon_steps)
        else:
            for name in HORIZON_FIELDS:
                del values[name]
        return values

    @classmethod
    def from_dict(cls, values):
        """Build a config from a dict, refusing unknown keys."""
        known = {f.name for f in fields(cls)}
        unknown = set(values) - known
        if unknown:
            raise ValueError(f'unknown model config keys: {sorted(unknown)}')
        return cls(**values)


def check_horizon_steps(horizon_steps, plan_steps=None):
    """Raise ValueError unless horizon_steps are increasing integers in 1..plan_steps."""
    values = list(horizon_steps)
    if (not all(isinstance(k, Integral) and not isinstance(k, bool) for k in values)
            or any(k < 1 for k in values) or any(b <= a for a, b in zip(values, values[1:]))):
        raise ValueError(f'horizon steps must be increasing positive integers, got {values}')
    if plan_steps is not None and values and values[-1] > plan_steps:
        raise ValueError(f'a horizon of {values[-1]} steps is longer than the plan\'s '
                         f'{plan_steps} steps')


class EnsembleLinear(nn.Module):
    """E independent linear layers applied with one batched matmul."""

    def __init__(self, n_members, in_features, out_features):
        super().__init__()
        self.weight = nn.Parameter(torch.empty(n_members, in_features, out_features))
        self.bias = nn.Parameter(torch.empty(n_members, 1, out_features))
        bound = 1.0 / math.sqrt(in_features)  # nn.Linear's default initialisation
        nn.init.uniform_(self.weight, -bound, bound)
        nn.init.uniform_(self.bias, -bound, bound)

    def forward(self, x):  # (E, M, in) -> (E, M, out)
        if x.stride(0) == 0 and x.shape[1] >= SHARED_GEMM_ROWS:  # the same rows for every member
            if torch.is_grad_enabled():
                return torch.stack([torch.addmm(b[0], x[0], w)
                                    for b, w in zip(self.bias, self.weight)])
            out = x.new_empty(*x.shape[:2], self.weight.shape[-1])
            for member, (b, w) in enumerate(zip(self.bias, self.weight)):
                torch.addmm(b[0], x[0], w, out=out[member])  # no stack copy (out= has no grad)
            return out
        return torch.baddbmm(self.bias, x, self.weight)


class EnsembleLayerNorm(nn.Module):
    """LayerNorm with separate affine parameters per member."""

    def __init__(self, n_members, dim):
        super().__init__()
        self.weight = nn.Parameter(torch.ones(n_members, 1, dim))
        self.bias = nn.Parameter(torch.zeros(n_members, 1, dim))

    def forward(self, x):  # (E, M, dim)
        return F.layer_norm(x, x.shape[-1:]) * self.weight + self.bias


class CrossAttentionLayer(nn.Module):
    """Post-norm decoder layer: the plan query attends over agents, then a feed-forward block.

    There is no self-attention: the query is the single plan token, for which self-attention is
    only a linear map.
    """

    def __init__(self, cfg):
        super().__init__()
        e, d = cfg.n_members, cfg.d
        self.n_heads = cfg.n_heads
        self.q_proj = EnsembleLinear(e, d, d)
        self.kv_proj = EnsembleLinear(e, d, 2 * d)
        self.out_proj = EnsembleLinear(e, d, d)
        self.norm1 = EnsembleLayerNorm(e, d)
        self.ffn_in = EnsembleLinear(e, d, cfg.ffn_dim)
        self.ffn_out = EnsembleLinear(e, cfg.ffn_dim, d)
        self.norm2 = EnsembleLayerNorm(e, d)
        self.dropout = nn.Dropout(cfg.dropout)

    def forward(self, query, agents, mask):
        # query (E, B, d), agents (E, B, K, d), mask (E, B, K) True where a key is real
        e, b, k, d = agents.shape
        h, dh = self.n_heads, d // self.n_heads
        q = self.q_proj(query).view(e * b, 1, h, dh).transpose(1, 2)  # (E*B, h, 1, dh)
        kv = self.kv_proj(agents.reshape(e, b * k, d)).view(e * b, k, 2, h, dh)
        key, value = kv.unbind(dim=2)
        key, value = key.transpose(1, 2), value.transpose(1, 2)  # (E*B, h, K, dh)
        attn_mask = mask.reshape(e * b, 1, 1, k)
        z = F.scaled_dot_product_attention(q, key, value, attn_mask=attn_mask,
                                           dropout_p=self.dropout.p if self.training else 0.0)
        z = self.out_proj(z.reshape(e, b, d))
        x = self.norm1(query + self.dropout(z))
        y = self.ffn_out(self.dropout(F.relu(self.ffn_in(x))))
        return self.norm2(x + self.dropout(y))


def _init_normal(param, std=0.02):
    """N(0, std) init, skipped on the meta device: a meta build (the checkpoint's shape check)
    needs no values, and normal_ there imports torch's decompositions, 2 s at every node start."""
    if not param.is_meta:
        nn.init.normal_(param, std=std)


class RiskMonitor(nn.Module):
    """Plan token queries the fused motion tokens; an MLP head gives the collision logit."""

    def __init__(self, cfg):
        super().__init__()
        e, d = cfg.n_members, cfg.d
        self.cfg = cfg
        # MLP fuser: an agent's N_m mode tokens, flattened, to one d-vector.
        self.fuser_in = EnsembleLinear(e, cfg.n_modes * d, cfg.hidden_dim)
        self.fuser_out = EnsembleLinear(e, cfg.hidden_dim, d)
        # A learned always-present key, so that a frame with no agents (N_a = 0) is well defined:
        # the plan token then attends to "no agent" instead of to an empty set.
        self.null_agent = nn.Parameter(torch.zeros(e, 1, 1, d))
        _init_normal(self.null_agent)
        if cfg.inputs == 'motion':  # the query that stands in for the plan token
            self.query = nn.Parameter(torch.zeros(e, 1, d))
            _init_normal(self.query)
        self.layers = nn.ModuleList(CrossAttentionLayer(cfg) for _ in range(cfg.n_layers))
        self.head_in = EnsembleLinear(e, d, cfg.hidden_dim)
        self.head_out = EnsembleLinear(e, cfg.hidden_dim, 1)
        self.dropout = nn.Dropout(cfg.dropout)
        if cfg.n_horizon_outputs:  # created last: the other weights initialise as without it
            self.horizon_out = EnsembleLinear(e, cfg.hidden_dim, cfg.n_horizon_outputs)

    def forward(self, plan_token, motion_tokens, agent_mask, mixup=None):
        """Return the collision logits (E, B) of every member."""
        return self.forward_all(plan_token, motion_tokens, agent_mask, mixup)[0]

    def forward_all(self, plan_token, motion_tokens, agent_mask, mixup=None):
        """Return (collision logits (E, B), horizon logits (E, B, H)) of one pass."""
        # plan_token (E, B, d), motion_tokens (E, B, A, N_m, d), agent_mask (E, B, A);
        # mixup: optional (lambda (E,), partner permutation (E, B)) from imbalance.draw_mixup
        if self.cfg.inputs == 'plan':
            motion_tokens, agent_mask = motion_tokens[:, :, :0], agent_mask[:, :, :0]
        elif self.cfg.inputs == 'motion':
            plan_token = self.query.expand(*plan_token.shape).to(plan_token.dtype)
        e, b, a, n_m, d = motion_tokens.shape
        flat = motion_tokens.reshape(e, b * a, n_m * d)
        pre = self.fuser_in(flat).view(e, b, a, self.cfg.hidden_dim)
        if mixup is not None:
            # fuser_in is affine, so mixing its output equals mixing the motion tokens (padded
            # slots included: a zero token maps to the bias) at a sixth of the memory traffic.
            plan_token = mix(plan_token, *mixup)
            pre = mix(pre, *mixup)
            agent_mask = agent_mask | agent_mask[torch.arange(e).unsqueeze(1), mixup[1]]
        agents = self.fuser_out(F.relu(pre.reshape(e, b * a, self.cfg.hidden_dim)))
        agents = agents.view(e, b, a, d)
        agents = torch.cat([self.null_agent.expand(e, b, 1, d).to(agents.dtype), agents], dim=2)
        mask = torch.cat([agent_mask.new_ones(e, b, 1), agent_mask], dim=2)  # (E, B, A+1)
        x = plan_token
        for layer in self.layers:
            x = layer(x, agents, mask)
        x = self.dropout(F.relu(self.head_in(x)))
        return head_logits(self, self.head_out, x)


def head_logits(model, out_layer, x):
    """Return (logits (E, B), horizon logits (E, B, H)) of a model's last hidden layer x (E, B, .).

    A horizon's logit is the main logit less the softplus of its own output and of every
    longer horizon's, so that by construction the horizon risks never decrease with the
    horizon (a collision within 1 s is one within 2 s) and never exceed the risk. A horizon of
    the whole plan is the same event as the risk (dataset.check_loss_steps makes their labels
    equal), so it is the main logit itself, not an output of its own.
    """
    cfg = model.cfg
    logit = out_layer(x).squeeze(-1)
    plan = logit.unsqueeze(-1)  # (E, B, 1)
    if cfg.n_horizon_outputs:  # log-odds from each shorter horizon up to the plan
        gaps = F.softplus(model.horizon_out(x)).flip(-1).cumsum(-1).flip(-1)  # (E, B, H')
        horizons = plan - gaps
    else:
        horizons = plan[..., :0]
    if len(cfg.horizon_steps) > cfg.n_horizon_outputs:
        horizons = torch.cat([horizons, plan], dim=-1)
    return logit, horizons


class LPFCN(nn.Module):
    """Two-layer fully connected network on the plan token alone (loss-prediction baseline)."""

    def __init__(self, cfg):
        super().__init__()
        self.cfg = cfg
        self.fc1 = EnsembleLinear(cfg.n_members, cfg.d, cfg.hidden_dim)
        self.fc2 = EnsembleLinear(cfg.n_members, cfg.hidden_dim, 1)
        self.dropout = nn.Dropout(cfg.dropout)
        if cfg.n_horizon_outputs:
            self.horizon_out = EnsembleLinear(cfg.n_members, cfg.hidden_dim,
                                              cfg.n_horizon_outputs)

    def forward(self, plan_token, motion_tokens=None, agent_mask=None, mixup=None):
        """Return the collision logits (E, B) of every member."""
        return self.forward_all(plan_token, motion_tokens, agent_mask, mixup)[0]

    def forward_all(self, plan_token, motion_tokens=None, agent_mask=None, mixup=None):
        """Return (collision logits (E, B), horizon logits (E, B, H)) of one pass."""
        # plan_token (E, B, d); the motion arguments are accepted and ignored
        if mixup is not None:
            plan_token = mix(plan_token, *mixup)
        return head_logits(self, self.fc2, self.dropout(F.relu(self.fc1(plan_token))))


def build_model(cfg):
    """Return the ensemble module the config describes."""
    return RiskMonitor(cfg) if cfg.model == 'riskmonitor' else LPFCN(cfg)


def broadcast_members(n_members, plan_token, motion_tokens, agent_mask):
    """Give shared (member-less) inputs a leading member axis, as views without copies."""
    # (B, d), (B, A, N_m, d), (B, A) -> (E, B, d), (E, B, A, N_m, d), (E, B, A)
    return (plan_token.expand(n_members, *plan_token.shape),
            motion_tokens.expand(n_members, *motion_tokens.shape),
            agent_mask.expand(n_members, *agent_mask.shape))


class Prediction(NamedTuple):
    """Risks of a batch of frames, the ensemble's and its members', overall and per horizon."""

    risk: torch.Tensor  # (B,) P(collision within the plan)
    member_risk: torch.Tensor  # (E, B)
    horizon_risk: torch.Tensor  # (B, H) P(collision within each of cfg.horizon_steps)
    member_horizon_risk: torch.Tensor  # (E, B, H)


@torch.no_grad()
def predict_all(model, plan_token, motion_tokens, agent_mask):
    """Return the Prediction of shared inputs in one pass, in eval mode.

    A model with a `calibration` (calibration.Calibration) returns calibrated risks; H is 0
    for a model without horizons.
    """
    logits, horizons = _eval_pass(model, model.forward_all, plan_token, motion_tokens,
                                  agent_mask)
    calibration = getattr(model, 'calibration', None)
    if calibration is not None:
        return Prediction(*calibration.apply_all(logits, horizons))
    member_risk = torch.sigmoid(logits.float())
    member_horizon_risk = torch.sigmoid(horizons.float())
    return Prediction(member_risk.mean(dim=0), member_risk, member_horizon_risk.mean(dim=0),
                      member_horizon_risk)


def predict_horizons(model, plan_token, motion_tokens, agent_mask):
    """Return (horizon risks (B, H), member horizon risks (E, B, H)); see predict_all."""
    prediction = predict_all(model, plan_token, motion_tokens, agent_mask)
    return prediction.horizon_risk, prediction.member_horizon_risk


@torch.no_grad()
def predict_risk(model, plan_token, motion_tokens, agent_mask):
    """Return (ensemble risk (B,), member risks (E, B)) for shared inputs, in eval mode.

    A model with a `calibration` (calibration.Calibration) returns calibrated risks.
    """
    logits = _eval_pass(model, model, plan_token, motion_tokens, agent_mask)
    calibration = getattr(model, 'calibration', None)  # checkpoint.load_checkpoint sets it
    if calibration is not None:
        return calibration.apply(logits)
    member_risk = torch.sigmoid(logits.float())  # the members' mean in fp32 at any precision
    return member_risk.mean(dim=0), member_risk


def _eval_pass(model, forward, plan_token, motion_tokens, agent_mask):
    was_training = model.training
    model.eval()
    try:
        return forward(*broadcast_members(model.cfg.n_members, plan_token, motion_tokens,
                                          agent_mask))
    finally:
        model.train(was_training)
