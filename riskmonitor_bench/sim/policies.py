"""Brake sources for closed-loop runs: a score of each frame and one brake rule on it.

Every brake is a score (`score(out: FrameOutput, context: FrameContext) -> float`, higher =
riskier, `reset()` between runs) turned into a decision by ScoreBrake: the node's brake policy
(riskmonitor_ros.brake.BrakePolicy: threshold, relative hysteresis, engage frames, minimum
hold) or, for the frame-by-frame comparison, score >= threshold on each frame alone. Scores
here: a checkpoint's risk of the frame's tokens (TokenRisk: RiskMonitor or LP-FCN), NeuroNCAP's
corridor (CorridorScore) and the true label (OracleScore); RBD's and GMM's are
evaluation.baselines' (evaluation.closed_loop builds them). A brake source is a callable
`brake(out, context) -> bool` for `episode.run_episode`; True applies the maximum deceleration
over the next control interval. Runs are independent: every brake restarts at a run's first
frame (or on `reset()`).
"""
import copy
import dataclasses
import time

import numpy as np
import torch

from riskmonitor_ros.brake import BrakePolicy, BrakeSettings
from riskmonitor_bench.sim import labels
from riskmonitor_bench.sim.controller import ControllerConfig, WaypointTracker
from riskmonitor_bench.sim.episode import drive_interval
from riskmonitor_bench.sim.scenarios import SIM_DT_S
from riskmonitor_bench.sim.perception import to_ego_frame
from riskmonitor_bench.sim.planner import bf16_round

# The threshold of a 0 / 1 score (corridor, oracle): any in (0, 1] decides the same.
INDICATOR_THRESHOLD = 0.5


class NoBrake:
    """The planner alone: never brake."""

    threshold = None
    settings = None

    def reset(self):
        """Nothing to forget."""

    def __call__(self, out, context):
        return False


class ScoreBrake:
    """Brake on a per-frame score: through the node's brake policy, or on each frame alone.

    `settings` (a BrakeSettings, default BrakeSettings()) gives hysteresis, engage_frames and
    min_hold_s; its threshold is replaced by `threshold`. With per_frame the settings are not
    used and a frame brakes when its score is at or over the threshold, whatever came before
    (BrakeSettings(engage_frames=1, min_hold_s=0, hysteresis=0) decides the same). The brake
    policy's clock is the frame's time in the run. `.risks` (the scores) and `.brakes` hold
    the current run's per-frame history.
    """

    def __init__(self, score, threshold, settings=None, per_frame=False):
        if not 0.0 <= threshold < float('inf'):
            raise ValueError(f'threshold must be finite and >= 0, got {threshold}')
        self.score, self.threshold, self.per_frame = score, float(threshold), bool(per_frame)
        # BrakeSettings holds risks' thresholds, in [0, 1]; a loss (RBD) may need a larger one.
        # The policy only tests score >= t and score < t (1 - hysteresis), which score / t
        # against 1 decides the same.
        self._divisor = max(self.threshold, 1.0)
        if self.per_frame:
            self.settings, self.policy = None, None
        else:
            self.settings = dataclasses.replace(settings or BrakeSettings(),
                                                threshold=self.threshold / self._divisor)
            self.policy = BrakePolicy(self.settings)
        self.reset()

    def settings_record(self):
        """Return the brake settings in use as a dict (threshold the score's), None per frame."""
        if self.settings is None:
            return None
        return {**dataclasses.asdict(self.settings), 'threshold': self.threshold}

    def reset(self):
        """Start a new run: release the brake, restart the score and clear the history."""
        if self.policy is not None:
            self.policy.reset()
        self.score.reset()
        self.risks: list[float] = []
        self.brakes: list[bool] = []

    def __call__(self, out, context):
        if context.frame == 0:
            self.reset()
        score = float(self.score(out, context))
        if self.per_frame:
            brake = score >= self.threshold
        else:
            # Sim time adds up 0.1 s steps; rounding keeps frame stamps exact multiples of 0.5 s.
            brake = self.policy.update(score / self._divisor, round(context.time_s, 3))
        self.risks.append(score)
        self.brakes.append(brake)
        return brake


class CorridorScore:
    """NeuroNCAP's baseline: 1.0 while a perceived object overlaps a corridor ahead, else 0.0.

    The corridor is a rectangle along the ego heading, `width_m` wide, starting at the ego's
    front bumper (so that its length is the free distance the ego covers in `horizon_s`) and
    `horizon_s` x ego speed long, at least `min_length_m`: a stopped or creeping ego keeps
    braking for what is right in front of it. It is straight, as in NeuroNCAP: on a curve it
    looks past the road, and it ignores anything approaching from the side until it is in it.
    """

    def __init__(self, width_m=5.0, horizon_s=2.0, min_length_m=2.0,
                 ego_length_m=labels.EGO_LENGTH_M):
        if width_m <= 0 or horizon_s <= 0 or min_length_m < 0:
            raise ValueError(f'corridor needs width_m > 0, horizon_s > 0, min_length_m >= 0; '
                             f'got {width_m}, {horizon_s}, {min_length_m}')
        self.width_m, self.horizon_s, self.min_length_m = width_m, horizon_s, min_length_m
        self.front_m = ego_length_m / 2  # ego-frame origin is the ego's centre

    def reset(self):
        """Nothing to forget: the corridor scores each frame alone."""

    def length_m(self, ego_speed):
        """Return the corridor length at `ego_speed` (m/s)."""
        return max(self.min_length_m, self.horizon_s * ego_speed)

    def occupied(self, agent_boxes, ego_speed):
        """Return whether any box (N_a, 5: x, y, length, width, heading; ego frame) overlaps."""
        if len(agent_boxes) == 0:
            return False
        length = self.length_m(ego_speed)
        boxes = torch.as_tensor(np.asarray(agent_boxes, np.float64).reshape(-1, 5))
        corridor_xy = boxes.new_tensor([self.front_m + length / 2, 0.0])
        corridor_half = boxes.new_tensor([length / 2, self.width_m / 2])
        depth = labels.box_penetration(corridor_xy, boxes.new_zeros(()), corridor_half,
                                       boxes[:, :2], boxes[:, 4], boxes[:, 2:4] / 2)
        return bool((depth > 0).any())

    def __call__(self, out, context):
        return float(self.occupied(out.agent_boxes, context.ego_speed))


class TokenRisk:
    """A checkpoint's ensemble risk of the frame's tokens, rounded to bf16 like the bags.

    RiskMonitor and LP-FCN checkpoints alike (riskmonitor_ros.frame_scorer.RiskScorer, as the
    node scores); `kind`, if given, must be the checkpoint's model kind. horizon_s: score the
    risk of a collision within this time-to-collision horizon (one of the checkpoint's) instead
    of along the whole plan, as the node's `brake_horizon_s`.
    """

    def __init__(self, checkpoint_path, kind=None, horizon_s=None):
        from riskmonitor_ros.frame_scorer import RiskScorer  # loads torch models: only when used
        from riskmonitor_ros.inference import resolve_precision

        # The precision by the CPU's native types, not by timing at load (the node's auto), so
        # that runs repeat and the closed loop through ROS (ros_brake.node_params) computes alike.
        self.scorer = RiskScorer(checkpoint_path, precision=resolve_precision('auto', 'cpu'))
        if kind is not None and self.scorer.cfg.model != kind:
            raise ValueError(f'{checkpoint_path} holds a {self.scorer.cfg.model!r} model, '
                             f'not {kind!r}')
        self.horizon = None  # index into the checkpoint's horizons; None: the whole plan
        if horizon_s is not None:
            horizons = self.scorer.horizons_s
            matches = [i for i, h in enumerate(horizons) if abs(h - horizon_s) < 1e-9]
            if not matches:
                raise ValueError(f'{checkpoint_path} has no {horizon_s:g} s horizon; its '
                                 f'horizons: {", ".join(f"{h:g} s" for h in horizons) or "none"}')
            self.horizon = matches[0]

    def reset(self):
        """Nothing to forget: the ensemble scores each frame alone."""

    def __call__(self, out, context=None):
        plan, motion = bf16_round(out.plan_token), bf16_round(out.motion_tokens)
        if self.horizon is None:
            return self.scorer.score(plan, motion)[0]
        return float(self.scorer.score_all(plan, motion)[2][self.horizon])


class RiskMonitorPolicy(ScoreBrake):
    """Brake on a checkpoint's risk (TokenRisk) through the node's brake policy.

    threshold None is the checkpoint's; `brake_settings` (a BrakeSettings) gives the other
    settings (default BrakeSettings'), its threshold is replaced by this one.
    """

    def __init__(self, checkpoint_path, threshold=None, brake_settings=None):
        risk = TokenRisk(checkpoint_path)
        super().__init__(risk, risk.scorer.record.threshold if threshold is None else threshold,
                         brake_settings)

    @property
    def scorer(self):
        """Return the checkpoint's RiskScorer."""
        return self.score.scorer

    def risk(self, out):
        """Return the ensemble risk of one FrameOutput's tokens, rounded to bf16 like the bags."""
        return self.score(out)


class OracleScore:
    """1.0 when the frame's true label is a collision, else 0.0: does the plan hit the future?

    The future is not known at decision time, so a copy of the live world is rolled forward
    over the plan's horizon with its ego tracking the plan without braking, and the plan is
    scored against the copy's agents with the label code (`labels.label_run`, 1 m safety
    distance). As in a recorded run, the roll-out ends with the control interval in which the
    ego collides. `.losses` (the true loss) and `.seconds` (cost per frame) hold the current
    run.
    """

    def __init__(self, controller_cfg=ControllerConfig(), step_s=0.5,
                 safety_m=labels.SAFETY_DISTANCE_M):
        self.controller_cfg, self.step_s, self.safety_m = controller_cfg, step_s, safety_m
        self.substeps = int(round(step_s / SIM_DT_S))
        self.reset()

    def reset(self):
        """Start a new run: clear the history."""
        self.losses: list[float] = []
        self.seconds: list[float] = []

    def true_loss(self, plan_waypoints, world):
        """Return the collision loss of ego-frame waypoints (T, 2) against a roll-out of world."""
        future = copy.deepcopy(world)  # the live world stays untouched
        ego = future.ego
        pose = (float(ego.position[0]), float(ego.position[1]), float(ego.heading))
        tracker = WaypointTracker(self.controller_cfg, self.step_s)
        tracker.set_plan(plan_waypoints, ego.position, ego.heading, future.time)
        states = [future.agent_states()]
        for _ in range(len(plan_waypoints)):
            drive_interval(future, tracker, False, self.substeps)
            states.append(future.agent_states())
            if future.crashed:
                break
        plans = np.asarray(plan_waypoints, np.float64)[None]
        return float(labels.label_run(plans, states, [pose], to_ego_frame, self.safety_m)[0])

    def __call__(self, out, context):
        start = time.perf_counter()
        loss = self.true_loss(out.plan_waypoints, context.world)
        self.seconds.append(time.perf_counter() - start)
        self.losses.append(loss)
        return float(loss > 0)
