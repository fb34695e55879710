"""Brake sources for closed-loop runs: the planner alone, NeuroNCAP corridor, RiskMonitor, oracle.

Each is a callable `policy(out: FrameOutput, context: FrameContext) -> bool` for
`episode.run_episode`; True applies the maximum deceleration over the next control interval.
Runs are independent: every policy restarts at a run's first frame (or on `reset()`).
"""
import copy
import time

import numpy as np
import torch

from riskmonitor_ros.brake import BrakePolicy, with_threshold
from riskmonitor_bench.sim import labels
from riskmonitor_bench.sim.controller import ControllerConfig, WaypointTracker
from riskmonitor_bench.sim.episode import drive_interval
from riskmonitor_bench.sim.scenarios import SIM_DT_S
from riskmonitor_bench.sim.perception import to_ego_frame
from riskmonitor_bench.sim.planner import bf16_round

POLICIES = ('planner', 'corridor', 'riskmonitor', 'oracle')


class NoBrake:
    """The planner alone: never brake."""

    def reset(self):
        """Nothing to forget."""

    def __call__(self, out, context):
        return False


class CorridorBrake:
    """NeuroNCAP's baseline: brake while a perceived object overlaps a corridor ahead of the ego.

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
        """Nothing to forget: the corridor decides on each frame alone."""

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
        return self.occupied(out.agent_boxes, context.ego_speed)


class RiskMonitorPolicy:
    """Brake on RiskMonitor's risk of the frame's bf16-rounded tokens, through the node's policy.

    threshold None is the checkpoint's; `brake_settings` (a BrakeSettings) gives the other
    settings (hysteresis, engage_frames, min_hold_s; default BrakeSettings'), its threshold is
    replaced by this one. The brake policy's clock is the frame's time in the run. `.risks` and
    `.brakes` hold the current run's per-frame history.
    """

    def __init__(self, checkpoint_path, threshold=None, brake_settings=None):
        from riskmonitor_ros.frame_scorer import RiskScorer  # loads torch models: only when used

        self.scorer = RiskScorer(checkpoint_path)
        self.settings = with_threshold(self.scorer.record.threshold, threshold, brake_settings)
        self.policy = BrakePolicy(self.settings)
        self.reset()

    @property
    def threshold(self):
        """Return the brake threshold in use."""
        return self.settings.threshold

    def reset(self):
        """Start a new run: release the brake and clear the history."""
        self.policy.reset()
        self.risks: list[float] = []
        self.brakes: list[bool] = []

    def risk(self, out):
        """Return the ensemble risk of one FrameOutput's tokens, rounded to bf16 like the bags."""
        risk, _ = self.scorer.score(bf16_round(out.plan_token), bf16_round(out.motion_tokens))
        return risk

    def __call__(self, out, context):
        if context.frame == 0:
            self.reset()
        risk = self.risk(out)
        # Sim time adds up 0.1 s steps; rounding keeps frame stamps exact multiples of 0.5 s.
        brake = self.policy.update(risk, round(context.time_s, 3))
        self.risks.append(risk)
        self.brakes.append(brake)
        return brake


class OracleBrake:
    """Brake on the frame's true label: does the plan collide with the others' true future?

    The future is not known at decision time, so a copy of the live world is rolled forward
    over the plan's horizon with its ego tracking the plan without braking, and the plan is
    scored against the copy's agents with the label code (`labels.label_run`, 1 m safety
    distance). As in a recorded run, the roll-out ends with the control interval in which the
    ego collides. `.losses`, `.brakes` and `.seconds` (cost per frame) hold the current run.
    """

    def __init__(self, controller_cfg=ControllerConfig(), step_s=0.5,
                 safety_m=labels.SAFETY_DISTANCE_M):
        self.controller_cfg, self.step_s, self.safety_m = controller_cfg, step_s, safety_m
        self.substeps = int(round(step_s / SIM_DT_S))
        self.reset()

    def reset(self):
        """Start a new run: clear the history."""
        self.losses: list[float] = []
        self.brakes: list[bool] = []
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
        if context.frame == 0:
            self.reset()
        start = time.perf_counter()
        loss = self.true_loss(out.plan_waypoints, context.world)
        self.seconds.append(time.perf_counter() - start)
        self.losses.append(loss)
        self.brakes.append(loss > 0)
        return loss > 0


def make_policy(name, checkpoint=None, threshold=None):
    """Return a new brake source by name (one of POLICIES); riskmonitor needs a checkpoint."""
    if name == 'planner':
        return NoBrake()
    if name == 'corridor':
        return CorridorBrake()
    if name == 'riskmonitor':
        if checkpoint is None:
            raise ValueError('the riskmonitor policy needs a checkpoint')
        return RiskMonitorPolicy(checkpoint, threshold)
    if name == 'oracle':
        return OracleBrake()
    raise ValueError(f'unknown policy {name!r}; policies: {", ".join(POLICIES)}')
