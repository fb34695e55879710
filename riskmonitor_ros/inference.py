"""RiskMonitor for inference: the same function as model.RiskMonitor with a third less arithmetic.

The plan query is a single token, and everything an agent passes through after the fuser's ReLU
is affine: the fuser's output layer (W_o, b_o), then the keys and values (W_k, W_v). Those maps
can act once on the query side instead of on every agent. With r_i an agent's hidden fuser
activation, n the null agent, and per head h (q_h already scaled by 1/sqrt(d_h)):

    score_hi = q_h . (r_i W_o W_kh + b_o W_kh + b_kh) = (W_o W_kh q_h) . r_i + q_h . key_shift_h
    z_h = (sum_i alpha_hi r_i) W_o W_vh + (1 - alpha_h0) value_shift_h + alpha_h0 null_value_h

so an agent costs the fuser's first layer (N_m d H multiply-adds, which the ReLU keeps per agent)
plus 2 h H for its score and its share of the pooled sum, instead of also H d + 2 d^2 for the
fuser's second layer and its key and value. At the default widths that is 6 d^2 instead of
9 d^2 an agent. The products W_o W_kh and W_o W_vh are computed once, in float64, when the model
is folded; the result equals RiskMonitor's up to float rounding (about 1e-6 in fp32).
"""
import copy
import math

import torch
from torch import nn
import torch.nn.functional as F

from riskmonitor_ros.model import head_logits, RiskMonitor

PRECISION_DTYPES = {'fp32': torch.float32, 'bf16': torch.bfloat16}
PRECISIONS = ('auto', 'bf16', 'fp32')


def resolve_precision(precision, device):
    """Return 'bf16' or 'fp32': auto picks bf16 on CUDA and on CPUs with native bf16 math."""
    if precision not in PRECISIONS:
        raise ValueError(f'precision must be one of {PRECISIONS}, got {precision!r}')
    if precision != 'auto':
        return precision
    if torch.device(device).type == 'cuda':
        return 'bf16'
    # Without AVX512-BF16 or AMX, bf16 is emulated on the CPU and slower than fp32.
    native = [getattr(torch.cpu, name, lambda: False)()
              for name in ('_is_avx512_bf16_supported', '_is_amx_tile_supported')]
    return 'bf16' if any(native) else 'fp32'


def dtype_of(precision):
    """Return the torch dtype of a resolved precision, 'bf16' or 'fp32'."""
    return PRECISION_DTYPES[precision]


def inference_model(model, precision):
    """Return a copy of model for inference in 'fp32' or 'bf16', RiskMonitor folded.

    bf16 casts the weights once, where autocast would cast them for every call and keep layer
    norms in fp32: the node and offline scoring both run this, so their arithmetic is the same.
    """
    if precision not in PRECISION_DTYPES:
        raise ValueError(f"precision must be 'bf16' or 'fp32', got {precision!r}")
    model = copy.deepcopy(model).eval()
    if isinstance(model, RiskMonitor):
        calibration = getattr(model, 'calibration', None)
        model = FoldedRiskMonitor(model)
        model.calibration = calibration  # predict_risk applies it, in fp32
    return model.to(PRECISION_DTYPES[precision]).eval()


def _heads(x, n_heads):
    # (E, ..., d) -> (E, n_heads, ..., d / n_heads), contiguous
    *lead, d = x.shape
    return x.view(*lead, n_heads, d // n_heads).movedim(-2, 1).contiguous()


class FoldedCrossAttention(nn.Module):
    """A CrossAttentionLayer whose keys and values are read straight off the hidden fuser units."""

    def __init__(self, layer, fuser_out, null_agent):
        super().__init__()
        self.n_heads = h = layer.n_heads
        for name in ('q_proj', 'out_proj', 'norm1', 'ffn_in', 'ffn_out', 'norm2'):
            setattr(self, name, getattr(layer, name))
        e, d = null_agent.shape[0], null_agent.shape[-1]
        with torch.no_grad():
            w_k, w_v = layer.kv_proj.weight.double().split(d, dim=2)  # (E, d, d), x @ W
            b_k, b_v = layer.kv_proj.bias.double().split(d, dim=2)  # (E, 1, d)
            w_o, b_o = fuser_out.weight.double(), fuser_out.bias.double()  # (E, H, d), (E, 1, d)
            null = null_agent.double().view(e, 1, d)
            # (E, h, d_h, H + 2): head h's key map, transposed for q_h @ it, with two more
            # columns, the agents' common key shift and the null agent's key: one product
            # gives every score's parts.
            key_map = _heads(w_o @ w_k, h).transpose(2, 3)  # (E, h, d_h, H)
            key_shift = _heads(b_o @ w_k + b_k, h).transpose(2, 3)  # (E, h, d_h, 1)
            null_key = _heads(null @ w_k + b_k, h).transpose(2, 3)
            self.register_buffer('key_map', torch.cat([key_map, key_shift, null_key],
                                                      dim=3).contiguous())
            # (E, h, H + 2, d_h): the value map, with the agents' common value shift and the
            # null agent's value as two more rows, weighted by (1 - alpha_0) and alpha_0.
            self.register_buffer('value_map', torch.cat([
                _heads(w_o @ w_v, h), _heads(b_o @ w_v + b_v, h), _heads(null @ w_v + b_v, h)],
                dim=2).contiguous())
        self.float()

    def forward(self, query, hidden, mask):
        # query (E, B, d), hidden (E, B, A, H) post-ReLU fuser units, mask (E, B, A)
        e, b, a, n_hidden = hidden.shape
        d = query.shape[-1]
        h, dh = self.n_heads, d // self.n_heads
        q = _heads(self.q_proj(query), h) / math.sqrt(dh)  # (E, h, B, d_h)
        q_all = torch.matmul(q, self.key_map).transpose(1, 2)  # (E, B, h, H + 2)
        q_hidden, agent_shift, null_score = q_all.split([n_hidden, 1, 1], dim=-1)
        # bmm on 3-d views reads hidden in place; a 4-d matmul would copy its transpose.
        flat = hidden.view(e * b, a, n_hidden)
        scores = torch.bmm(q_hidden.reshape(e * b, h, n_hidden), flat.transpose(1, 2))
        scores = scores.view(e, b, h, a) + agent_shift
        scores = scores.masked_fill(~mask.unsqueeze(2), float('-inf'))
        alpha = torch.cat([null_score, scores], dim=-1).float().softmax(-1)
        alpha = alpha.to(hidden.dtype)  # (E, B, h, 1 + A), the null agent first
        pooled = torch.bmm(alpha[..., 1:].reshape(e * b, h, a), flat)  # (E*B, h, H)
        alpha_null = alpha[..., :1].reshape(e * b, h, 1)
        pooled = torch.cat([pooled, 1 - alpha_null, alpha_null], dim=-1)  # (E*B, h, H + 2)
        pooled = pooled.view(e, b, h, n_hidden + 2).transpose(1, 2)  # (E, h, B, H + 2)
        z = torch.matmul(pooled, self.value_map)  # (E, h, B, d_h)
        z = self.out_proj(z.transpose(1, 2).reshape(e, b, d))
        x = self.norm1(query + z)
        return self.norm2(x + self.ffn_out(F.relu(self.ffn_in(x))))


class FoldedRiskMonitor(nn.Module):
    """A trained RiskMonitor for inference only: the same inputs, logits and checkpoint config."""

    def __init__(self, model):
        super().__init__()
        self.cfg = model.cfg
        # Inference gives every member the same motion tokens: then the members' first fuser
        # layers are one GEMM, x (B N_a, N_m d) @ (N_m d, E H), the machine's widest (and the
        # benchmark's floor), instead of E narrow ones. The weights are kept once, in that
        # layout; members with their own tokens read them as E strided (N_m d, H) blocks.
        e, n_in, n_hidden = model.fuser_in.weight.shape
        with torch.no_grad():
            self.register_buffer('fuser_in_wide', model.fuser_in.weight.detach().permute(
                1, 0, 2).reshape(n_in, e * n_hidden).contiguous())
            self.register_buffer('fuser_in_wide_bias',
                                 model.fuser_in.bias.detach().reshape(e * n_hidden).clone())
        if model.cfg.inputs == 'motion':
            self.query = model.query
        self.layers = nn.ModuleList(FoldedCrossAttention(layer, model.fuser_out, model.null_agent)
                                    for layer in model.layers)
        self.head_in, self.head_out = model.head_in, model.head_out
        if model.cfg.n_horizon_outputs:
            self.horizon_out = model.horizon_out
        self.eval()

    def forward(self, plan_token, motion_tokens, agent_mask, mixup=None):
        """Return the collision logits (E, B) of every member."""
        return self.forward_all(plan_token, motion_tokens, agent_mask, mixup)[0]

    def forward_all(self, plan_token, motion_tokens, agent_mask, mixup=None):
        """Return (collision logits (E, B), horizon logits (E, B, H)), as RiskMonitor's."""
        # plan_token (E, B, d), motion_tokens (E, B, A, N_m, d), agent_mask (E, B, A)
        if mixup is not None or self.training:
            raise RuntimeError('a folded RiskMonitor is for inference; train model.RiskMonitor')
        if self.cfg.inputs == 'plan':
            motion_tokens, agent_mask = motion_tokens[:, :, :0], agent_mask[:, :, :0]
        elif self.cfg.inputs == 'motion':
            plan_token = self.query.expand(*plan_token.shape).to(plan_token.dtype)
        e, b, a, n_m, d = motion_tokens.shape
        n_hidden = self.cfg.hidden_dim
        if motion_tokens.stride(0) == 0:  # shared by the members (model.broadcast_members)
            wide = torch.addmm(self.fuser_in_wide_bias, motion_tokens[0].reshape(b * a, n_m * d),
                               self.fuser_in_wide)  # (B A, E H)
            hidden = F.relu(wide, inplace=True).view(b * a, e, n_hidden).transpose(0, 1)
            hidden = hidden.contiguous().view(e, b, a, n_hidden)
        else:
            weight = self.fuser_in_wide.view(n_m * d, e, n_hidden).transpose(0, 1)
            bias = self.fuser_in_wide_bias.view(e, 1, n_hidden)
            hidden = F.relu(torch.baddbmm(bias, motion_tokens.reshape(e, b * a, n_m * d),
                                          weight), inplace=True).view(e, b, a, n_hidden)
        x = plan_token
        for layer in self.layers:
            x = layer(x, hidden, agent_mask)
        return head_logits(self, self.head_out, F.relu(self.head_in(x)))
