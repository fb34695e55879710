"""The paper's prediction-driven baselines: RBD, the chained GMM and MC Dropout.

Each reads the planner's own outputs of a frame (frames.PlannerFrames) and maps them to a risk
behind one interface, Method: `fit` on validation frames, then `score` gives (F,) float64 risks,
higher = riskier. RBD and GMM read the plan waypoints and the perceived agents' boxes,
trajectories and mode scores; MC Dropout reruns the planner's plan head on the plan token.
"""
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import torch
from torch import nn

from riskmonitor_bench.evaluation.frames import PlannerFrames
from riskmonitor_bench.evaluation.timing import median_ms
from riskmonitor_ros import geometry
from riskmonitor_ros.fusion import SIGMA0_GRID  # the node's fused monitor uses the same
from riskmonitor_ros.metrics import average_precision
from riskmonitor_bench.sim import labels
from riskmonitor_bench.resources import DEFAULT_PLANNER
from riskmonitor_bench.sim.planner import AGENT_FEATURES, load_planner, STEP_SCALE_M

CHUNK_FRAMES = 1024  # frames per padded batch: a few MB at N_a = 16


class Method(Protocol):
    """A collision-risk method: choose its hyper-parameters on validation, then score frames."""

    name: str
    is_probability: bool  # scores are probabilities in [0, 1] (ECE is defined)

    def fit(self, val: PlannerFrames) -> None:
        """Choose hyper-parameters on validation frames (may do nothing)."""

    def score(self, frames: PlannerFrames) -> np.ndarray:
        """Return (F,) float64 risks, higher = riskier."""


@dataclass
class _Batch:
    """Frames padded to their largest N_a (at least 1), float64."""

    plans: torch.Tensor  # (B, T, 2)
    trajectories: torch.Tensor  # (B, A, N_m, T, 2)
    mode_scores: torch.Tensor  # (B, A, N_m)
    boxes: torch.Tensor  # (B, A, 5)
    valid: torch.Tensor  # (B, A) bool


def _batches(frames, size=CHUNK_FRAMES):
    """Yield _Batch of consecutive frames, `size` at a time."""
    for start in range(0, len(frames), size):
        index = range(start, min(start + size, len(frames)))
        counts = [frames.agent_boxes[i].shape[0] for i in index]
        n_modes, n_steps = frames.trajectories[start].shape[1:3]
        a_max = max(1, max(counts))
        trajectories = np.zeros((len(index), a_max, n_modes, n_steps, 2))
        scores = np.zeros((len(index), a_max, n_modes))
        boxes = np.zeros((len(index), a_max, 5))
        for row, (i, n) in enumerate(zip(index, counts)):
            trajectories[row, :n] = frames.trajectories[i]
            scores[row, :n] = frames.mode_scores[i]
            boxes[row, :n] = frames.agent_boxes[i]
        valid = np.arange(a_max) < np.array(counts)[:, None]
        yield _Batch(torch.as_tensor(frames.plan_waypoints[start:start + len(index)],
                                     dtype=torch.float64),
                     torch.from_numpy(trajectories), torch.from_numpy(scores),
                     torch.from_numpy(boxes), torch.from_numpy(valid))


def one_frame(out):
    """Return one planner frame (a sim FrameOutput) as PlannerFrames, for scoring in the loop.

    Arrays are float32, as the bags store them, so a frame scores the same in the closed loop
    as read back from a bag.
    """
    return PlannerFrames(
        stamp_ns=np.zeros(1, np.int64),
        plan_token=np.asarray(out.plan_token, np.float32).reshape(1, -1),
        plan_waypoints=np.asarray(out.plan_waypoints, np.float32)[None],
        trajectories=[np.asarray(out.trajectories, np.float32)],
        mode_scores=[np.asarray(out.mode_scores, np.float32)],
        agent_boxes=[np.asarray(out.agent_boxes, np.float32).reshape(-1, 5)],
        collision_loss=np.zeros(1, np.float32), bag_index=np.zeros(1, np.int32),
        sequence=np.zeros(1, np.int64), scene=np.array(['closed loop']),
        scenario_type=np.array(['unknown']))


def _score_batches(batches, score_batch):
    """Return the (F,) float64 concatenation of score_batch(_Batch) over padded batches."""
    with torch.no_grad():
        parts = [score_batch(batch).numpy() for batch in batches]
    return np.concatenate(parts).astype(np.float64) if parts else np.zeros(0)


class RBD:
    """Rule-based discriminator: the planner's collision loss against its own predictions.

    The label's collision loss (labels.collision_loss, 1 m safety distance) of the plan
    against every perceived agent's box moved along its predicted trajectory: the
    highest-scoring mode (mode='top') or every mode as an agent of its own (mode='all').
    With indicator=True the score is loss > 0 as 0 / 1, which is a (hard) probability.
    """

    def __init__(self, safety_m=labels.SAFETY_DISTANCE_M, mode='top', indicator=False):
        if mode not in ('top', 'all'):
            raise ValueError(f"mode must be 'top' or 'all', got {mode!r}")
        self.safety_m, self.mode, self.indicator = float(safety_m), mode, bool(indicator)
        self.name = 'rbd_indicator' if indicator else 'rbd'
        self.is_probability = self.indicator

    def fit(self, val):
        """Do nothing: RBD has no hyper-parameters to fit."""

    def _loss(self, batch):
        return geometry.rbd_loss(batch.plans, batch.trajectories, batch.mode_scores,
                                 batch.boxes, batch.valid, self.mode, self.safety_m)

    def score(self, frames):
        """Return (F,) collision losses (or 0 / 1 with indicator) of the plans."""
        loss = _score_batches(_batches(frames), self._loss)
        return (loss > 0).astype(np.float64) if self.indicator else loss


class GMM:
    """The paper's chained GMM: each agent's modes as a Gaussian mixture per horizon step.

    For agent a and step k (1-based): p(x_k) = sum_m pi_m N(x_k; mu_{a,k,m}, k sigma0 I);
    P(c | a, k) is its mass over the ego box at plan waypoint k, P(c | k) =
    1 - prod_a (1 - P(c | a, k)) and P(c) = 1 - prod_k (1 - P(c | k)). `fit` picks sigma0
    (m^2) on validation AP over `sigma0_grid`; `sigma0` is the value in use.
    """

    name = 'gmm'
    is_probability = True

    def __init__(self, sigma0_grid=SIGMA0_GRID, sigma0=1.0, safety_m=labels.SAFETY_DISTANCE_M):
        self.sigma0_grid = tuple(float(s) for s in sigma0_grid)
        if not self.sigma0_grid or min(self.sigma0_grid) <= 0 or sigma0 <= 0:
            raise ValueError('sigma0 values must be positive')
        self.sigma0 = float(sigma0)
        # The box D is the ego box inflated by the label's safety distance: the label calls an
        # agent within 1 m of the ego box a collision, and P(c) should estimate that event.
        # The agent's own extent is not added: the paper's mixture is over its position only.
        self.safety_m = float(safety_m)
        self.validation_ap = {}  # sigma0 -> validation AP, after fit

    def fit(self, val):
        """Set sigma0 to the grid value with the best average precision on `val`."""
        if not val.labels.any():
            raise ValueError('GMM.fit needs validation frames with at least one collision')
        batches = list(_batches(val))  # padded once for the whole grid
        self.validation_ap = {s: average_precision(val.labels, self._probability(batches, s))
                              for s in self.sigma0_grid}
        self.sigma0 = max(self.validation_ap, key=self.validation_ap.get)

    def _probability(self, batches, sigma0):
        def batch_probability(batch):
            return geometry.gmm_probability(batch.plans, batch.trajectories, batch.mode_scores,
                                            batch.valid, sigma0, self.safety_m)
        return _score_batches(batches, batch_probability)

    def score(self, frames):
        """Return (F,) collision probabilities at the current sigma0."""
        return self._probability(_batches(frames), self.sigma0)


class MCDropout:
    """Monte Carlo Dropout: the spread of K planned endpoints with the plan head's dropout on.

    Score = trace of the covariance of the K endpoints (last waypoint, m^2). The planner's
    dropout sits only in plan_head, whose input is the plan token, and everything before it is
    deterministic; so K stochastic passes of plan_head on the stored plan token are exactly K
    stochastic passes of the whole planner, at a fraction of the cost (cost_per_frame_ms
    measures both). The bags store the plan token at bfloat16 precision, as RiskMonitor reads
    it. Passes are seeded per score call, so the scores are deterministic. planner_path: the
    planner that made the frames' plan tokens (default that of the sample bags).
    """

    name = 'mc_dropout'
    is_probability = False

    def __init__(self, planner_path=DEFAULT_PLANNER, k=10, seed=0, dropout=None):
        if k < 2:
            raise ValueError(f'MC Dropout needs k >= 2 passes for a covariance, got {k}')
        self.model, _ = load_planner(planner_path)
        self.k, self.seed = int(k), int(seed)
        if dropout is not None:  # None keeps the planner's rate (0.1, the paper's)
            for module in self.model.plan_head.modules():
                if isinstance(module, nn.Dropout):
                    module.p = float(dropout)

    def fit(self, val):
        """Do nothing: MC Dropout has no hyper-parameters to fit."""

    def endpoints(self, plan_token):
        """Return (B, K, 2) planned endpoints (m, ego frame) of K dropout passes per token."""
        head, cfg = self.model.plan_head, self.model.cfg
        head.train()  # dropout on; the other layers of the head have no train mode
        try:
            with torch.no_grad():
                steps = head(plan_token.repeat_interleave(self.k, dim=0))  # (B * K, T * 2)
        finally:
            head.eval()
        # As Planner.forward: waypoints are cumulative steps, in units of STEP_SCALE_M.
        plan = torch.cumsum(steps.reshape(-1, self.k, cfg.n_steps, 2), dim=2) * STEP_SCALE_M
        return plan[:, :, -1]

    def score(self, frames):
        """Return (F,) traces of the endpoint covariance over K passes (m^2)."""
        tokens = torch.from_numpy(np.ascontiguousarray(frames.plan_token, np.float32))
        spreads = []
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(self.seed)
            for start in range(0, len(frames), CHUNK_FRAMES):
                ends = self.endpoints(tokens[start:start + CHUNK_FRAMES])
                spreads.append(ends.double().var(dim=1).sum(dim=-1).numpy())
        return np.concatenate(spreads) if spreads else np.zeros(0)

    def cost_per_frame_ms(self, n_agents=16, repeats=30):
        """Return the median wall time (ms) of one frame's K passes: plan head only and full.

        'plan_head_ms': K passes of plan_head on one plan token (what score does);
        'full_planner_ms': K successive full planner passes on one frame of n_agents random
        agents (MC Dropout on a planner one cannot cut open); 'full_planner_batched_ms': the
        same K passes as one batch of K.
        """
        cfg = self.model.cfg
        generator = torch.Generator().manual_seed(self.seed)
        ego = torch.randn(1, cfg.ego_features, generator=generator)
        agents = torch.randn(1, n_agents, AGENT_FEATURES, generator=generator)
        mask = torch.ones(1, n_agents, dtype=torch.bool)
        token = torch.randn(1, cfg.d, generator=generator)

        def full(batch):
            self.model.plan_head.train()
            try:
                with torch.no_grad():
                    for _ in range(self.k // batch):
                        self.model(ego.expand(batch, -1), agents.expand(batch, -1, -1),
                                   mask.expand(batch, -1))
            finally:
                self.model.plan_head.eval()

        runs = {'plan_head_ms': lambda: self.endpoints(token),
                'full_planner_ms': lambda: full(1),
                'full_planner_batched_ms': lambda: full(self.k)}
        cost = {'k': self.k, 'n_agents': n_agents, 'threads': torch.get_num_threads()}
        for key, run in runs.items():
            cost[key] = median_ms(run, repeats)
        return cost


BASELINES = {'rbd': RBD, 'gmm': GMM, 'mc_dropout': MCDropout}
