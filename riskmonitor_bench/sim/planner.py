"""A small end-to-end planner, our stand-in for UniAD / VAD, and its self-describing weights.

Like UniAD and VAD: agent queries (one per perceived agent and mode) attend to the scene and
become the motion tokens (N_a, N_m, d), which decode into N_m trajectories with scores; the ego
query attends to the motion tokens and becomes the plan token (d), which the plan head (with
dropout, for MC Dropout) decodes into N_T waypoints 0.5 s apart. Input: the perceived agents
(perception.PerceivedScene) and the route command (the route's centre line ahead, a turn
command and the target speed), all in the ego frame.
"""
from dataclasses import asdict, dataclass
import hashlib
import json
from pathlib import Path

import numpy as np
from safetensors import safe_open, SafetensorError
from safetensors.torch import save_file
import torch
from torch import nn

FORMAT = 'riskmonitor_bench.sim.planner'
# The format's name before the benchmark world became its own package: such files still load.
FORMATS_READ = (FORMAT, 'riskmonitor_ros.sim.planner')
AGENT_FEATURES = 9  # x, y, cos h, sin h, vx, vy, length, width, presence
COMMANDS = ('straight', 'turn_positive', 'turn_negative')  # sign of the route's heading change
POS_SCALE_M = 40.0
SPEED_SCALE = 15.0
STEP_SCALE_M = 10.0  # waypoint offsets are predicted in units of 10 m


@dataclass
class PlannerConfig:
    """Architecture; d = 256 and N_m = 6 match UniAD and VAD."""

    d: int = 256
    n_modes: int = 6
    n_steps: int = 6  # N_T: 3 s at 0.5 s
    step_s: float = 0.5
    n_heads: int = 8
    ff: int = 512
    dropout: float = 0.1  # plan head only; the paper's MC Dropout rate
    route_points: int = 10
    route_spacing_m: float = 5.0

    def __post_init__(self):
        assert self.d % self.n_heads == 0, 'd must be a multiple of n_heads'

    @property
    def ego_features(self):
        """Return the ego input width: speed, target speed, command, route points."""
        return 2 + len(COMMANDS) + 2 * self.route_points

    def to_dict(self):
        """Return the config as a dict."""
        return asdict(self)


class Block(nn.Module):
    """Post-norm attention block: queries attend to keys/values, then a feed-forward layer."""

    def __init__(self, d, n_heads, ff):
        super().__init__()
        self.attn = nn.MultiheadAttention(d, n_heads, batch_first=True)
        self.norm1, self.norm2 = nn.LayerNorm(d), nn.LayerNorm(d)
        self.ff = nn.Sequential(nn.Linear(d, ff), nn.ReLU(), nn.Linear(ff, d))

    def forward(self, q, kv, pad_mask):
        q = self.norm1(q + self.attn(q, kv, kv, key_padding_mask=pad_mask, need_weights=False)[0])
        return self.norm2(q + self.ff(q))


def _mlp(n_in, d, n_out):
    return nn.Sequential(nn.Linear(n_in, d), nn.ReLU(), nn.Linear(d, n_out))


class Planner(nn.Module):
    """Perceived scene + route -> motion tokens, trajectories, mode scores, plan token, plan."""

    def __init__(self, cfg: PlannerConfig):
        super().__init__()
        self.cfg = cfg
        d = cfg.d
        self.agent_encoder = _mlp(AGENT_FEATURES, d, d)
        self.ego_encoder = _mlp(cfg.ego_features, d, d)
        self.mode_embedding = nn.Parameter(torch.randn(cfg.n_modes, d) * 0.02)
        self.scene_block = Block(d, cfg.n_heads, cfg.ff)  # agents and ego attend to the scene
        self.motion_block = Block(d, cfg.n_heads, cfg.ff)  # agent-mode queries -> motion tokens
        self.plan_block = Block(d, cfg.n_heads, cfg.ff)  # ego query over motion tokens
        self.no_agent = nn.Parameter(torch.zeros(1, 1, d))  # makes N_a = 0 well defined
        self.traj_head = _mlp(d, d, cfg.n_steps * 2)
        self.score_head = _mlp(d, d // 2, 1)
        # UniAD's reg branch: the plan token is this head's input; dropout before its last layer.
        self.plan_head = nn.Sequential(nn.Linear(d, d), nn.ReLU(), nn.Dropout(cfg.dropout),
                                       nn.Linear(d, cfg.n_steps * 2))

    def forward(self, ego, agents, mask):
        """ego (B, E), agents (B, A, 9), mask (B, A) True where an agent is present."""
        cfg = self.cfg
        b, a = agents.shape[:2]
        ego_q = self.ego_encoder(ego)[:, None]  # (B, 1, d)
        scene = torch.cat([ego_q, self.agent_encoder(agents)], dim=1)  # (B, 1 + A, d)
        pad = torch.cat([mask.new_zeros(b, 1), ~mask], dim=1)
        scene = self.scene_block(scene, scene, pad)
        queries = scene[:, 1:, None, :] + self.mode_embedding  # (B, A, N_m, d)
        queries = queries.reshape(b, a * cfg.n_modes, cfg.d)
        motion = self.motion_block(queries, scene, pad).reshape(b, a, cfg.n_modes, cfg.d)
        keys = torch.cat([self.no_agent.expand(b, 1, cfg.d), motion.reshape(b, -1, cfg.d)], 1)
        key_pad = torch.cat([mask.new_zeros(b, 1), (~mask).repeat_interleave(cfg.n_modes, 1)], 1)
        plan_token = self.plan_block(scene[:, :1], keys, key_pad)[:, 0]  # (B, d)
        steps = self.traj_head(motion).reshape(b, a, cfg.n_modes, cfg.n_steps, 2)
        origin = agents[..., None, None, :2] * POS_SCALE_M
        trajectories = origin + torch.cumsum(steps, dim=-2) * STEP_SCALE_M  # (B, A, N_m, T, 2)
        mode_logits = self.score_head(motion)[..., 0]  # (B, A, N_m)
        plan = torch.cumsum(self.plan_head(plan_token).reshape(b, cfg.n_steps, 2), dim=1)
        return {'plan_token': plan_token, 'motion_tokens': motion, 'plan': plan * STEP_SCALE_M,
                'trajectories': trajectories, 'mode_logits': mode_logits}


def tap_points(cfg):
    """Return where this planner's tokens are, for riskmonitor_ros.planner_tap.TokenTap: the
    plan token is plan_block's output (the plan head's input), the motion tokens motion_block's
    (B, A * N_m, d) output, batch 0."""
    from riskmonitor_ros.planner_tap import TapPoint

    return {'plan': TapPoint('plan_block', lambda out: out[0, 0]),
            'motion': TapPoint('motion_block',
                               lambda out: out[0].unflatten(0, (-1, cfg.n_modes)))}


def command_of(route_xy):
    """Return the index in COMMANDS of an ego-frame route centre line (P, 2)."""
    end = route_xy[-1] - route_xy[-3] if len(route_xy) >= 3 else route_xy[-1]
    turn = np.arctan2(end[1], end[0])
    return 0 if abs(turn) < np.radians(30) else (1 if turn > 0 else 2)


def featurize(scene, ego_speed, target_speed, route_xy):
    """Return (ego (E,), agents (N_a, 9)) planner inputs of a PerceivedScene and the route."""
    command = np.zeros(len(COMMANDS))
    command[command_of(route_xy)] = 1.0
    ego = np.concatenate([[ego_speed / SPEED_SCALE, target_speed / SPEED_SCALE], command,
                          (np.asarray(route_xy) / POS_SCALE_M).ravel()])
    b = scene.boxes
    agents = np.stack([b[:, 0] / POS_SCALE_M, b[:, 1] / POS_SCALE_M, np.cos(b[:, 4]),
                       np.sin(b[:, 4]), scene.velocity[:, 0] / SPEED_SCALE,
                       scene.velocity[:, 1] / SPEED_SCALE, b[:, 2] / 5.0, b[:, 3] / 2.0,
                       np.ones(len(b))], axis=1) if len(b) else np.zeros((0, AGENT_FEATURES))
    return ego.astype(np.float32), agents.astype(np.float32)


def weights_digest(state):
    """Return a SHA-256 over tensor names, dtypes, shapes and bytes."""
    digest = hashlib.sha256()
    for name in sorted(state):
        t = state[name].contiguous()
        digest.update(f'{name}|{t.dtype}|{tuple(t.shape)}|'.encode())
        digest.update(t.view(torch.uint8).numpy().tobytes() if t.numel() else b'')
    return digest.hexdigest()


def save_planner(path, model, info=None, dtype=torch.float16):
    """Write weights (as `dtype`) with the config, info and a SHA-256 in the metadata."""
    state = {k: v.detach().cpu().to(dtype).contiguous() for k, v in model.state_dict().items()}
    metadata = {'format': FORMAT, 'config': json.dumps(model.cfg.to_dict(), sort_keys=True),
                'info': json.dumps(info or {}, sort_keys=True), 'weights_sha256':
                weights_digest(state)}
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    save_file(state, str(path), metadata=metadata)


def load_planner(path):
    """Return (Planner in eval mode, float32, info dict) from a file written by save_planner."""
    try:
        with safe_open(str(path), framework='pt') as f:
            meta = f.metadata() or {}
            state = {k: f.get_tensor(k) for k in f.keys()}
    except (SafetensorError, OSError) as err:
        raise ValueError(f'{path}: not a readable safetensors file ({err})') from None
    if meta.get('format') not in FORMATS_READ:
        raise ValueError(f'{path}: not a planner file (format {meta.get("format")!r})')
    if weights_digest(state) != meta.get('weights_sha256'):
        raise ValueError(f'{path}: weights do not match their recorded SHA-256')
    model = Planner(PlannerConfig(**json.loads(meta['config'])))
    model.load_state_dict({k: v.float() for k, v in state.items()})
    info = json.loads(meta.get('info', '{}'))
    info['weights_sha256'] = meta['weights_sha256']
    return model.eval(), info


def bf16_round(x):
    """Return float32 tokens rounded to bfloat16 precision, as bags store and the loop sends."""
    # bfloat16 is what training keeps anyway, and it halves the bags' size.
    return torch.from_numpy(np.ascontiguousarray(x, np.float32)).bfloat16().float().numpy()
