"""A token tap for PyTorch planners: forward hooks that hand each frame's tokens to a publisher.

A planner team attaches a TokenTap to its model once, naming the module whose output (or input)
is the plan token and the one whose is the motion tokens, and wraps each forward pass in
`tap.frame(stamp_ns)`. The hooks keep a reference to the two tensors (no copy); when the frame
ends the tap hands them, reshaped to the token contract (plan (1, d), motion (N_a * N_m, d)),
to its sink with the frame's stamp, after the planner's forward has returned. The ROS sink
(RosTokenPublisher) copies each tensor once, into its message: that is the only copy of a CPU
float32 tensor (a tensor on a GPU, or of another dtype, is moved or converted first).

Where the tokens are in public planners (their paper's appendix and source; docs/planner_tap.md):

- UniAD (OpenDriveLab/UniAD, `projects/mmdet3d_plugin/uniad/dense_heads/`): the plan token is
  the input of the planning head's final regression branch, `planning_head.reg_branch` (the
  output of `planning_head.attn_module`, the plan query after attending to the BEV, (1, 1, 256));
  the motion tokens are the motion head's trajectory queries, `motion_head.motionformer`'s first
  output (`inter_states`, (n_dec, B, A + 1, 6, 256)): last layer, batch 0, without the last
  query (the ego's own).
- VAD (hustvl/VAD, `projects/mmdet3d_plugin/VAD/VAD_head.py`): the plan token is the input of
  `pts_bbox_head.ego_fut_decoder` (`ego_feats`, (B, 1, 2D)); the motion tokens are the input of
  `pts_bbox_head.traj_branches.0` (`motion_hs`, (B, A, 6, 2D)).

`UNIAD` and `VAD` below are those tap points, to pass to TokenTap as they are.
"""
import contextlib
from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np
import torch

from riskmonitor_ros import bag


class TapError(RuntimeError):
    """A tap point that does not fit the model, or a frame whose hooks did not fire once."""


@dataclass(frozen=True)
class TapPoint:
    """Where a token is: a submodule (dotted name, as model.get_submodule), its output or its
    input (input=True: the first positional argument), and a select() that takes one frame's
    token out of it (plan: (d,) or (1, d); motion: (N_a, N_m, d))."""

    module: str
    select: Optional[Callable] = None
    input: bool = False

    def take(self, value):
        return value if self.select is None else self.select(value)


def _first(value):
    return value[0] if isinstance(value, (tuple, list)) else value


UNIAD = {
    'plan': TapPoint('planning_head.reg_branch', lambda x: x[0, 0], input=True),
    'motion': TapPoint('motion_head.motionformer', lambda out: _first(out)[-1, 0, :-1]),
}
VAD = {
    'plan': TapPoint('pts_bbox_head.ego_fut_decoder', lambda x: x[0, 0], input=True),
    'motion': TapPoint('pts_bbox_head.traj_branches.0', lambda x: x[0], input=True),
}


class TokenTap:
    """Forward hooks on a planner that give each frame's plan token and motion tokens to sink.

    sink(stamp_ns, {topic: array}) receives the frame's tensors as numpy arrays in the bag
    layout (bag.PLAN_TOKEN_TOPIC (1, d), bag.MOTION_TOKENS_TOPIC (N_a * N_m, d), and any
    explicit outputs given to the frame). Outside tap.frame() the hooks do nothing, so the
    model trains and runs as before; close() removes them.
    """

    def __init__(self, model, plan, motion, sink):
        self.sink = sink
        self._frame = None
        self._handles = []
        for kind, point in (('plan', plan), ('motion', motion)):
            try:
                module = model.get_submodule(point.module)
            except AttributeError as err:
                raise TapError(f'{type(model).__name__} has no submodule {point.module!r} '
                               f'({kind} token): {err}') from None
            if point.input:
                hook = module.register_forward_pre_hook(
                    lambda _, args, k=kind, p=point: self._capture(k, p, args[0]))
            else:
                hook = module.register_forward_hook(
                    lambda _, args, out, k=kind, p=point: self._capture(k, p, out))
            self._handles.append(hook)
        self.points = {'plan': plan, 'motion': motion}

    def _capture(self, kind, point, value):
        if self._frame is None:
            return
        if kind in self._frame:
            raise TapError(f'{point.module} ran twice in one frame ({kind} token): tap a '
                           'module that runs once a forward pass')
        self._frame[kind] = point.take(value)

    @contextlib.contextmanager
    def frame(self, stamp_ns, **explicit):
        """Capture the forward pass run inside the block as the frame at stamp_ns and give it
        to the sink when the block ends. explicit: the planner's explicit outputs to publish
        with it (explicit_outputs' arguments), e.g. set on the yielded dict inside the block."""
        if self._frame is not None:
            raise TapError('tap.frame() blocks do not nest')
        self._frame = {}
        extras = dict(explicit)
        try:
            yield extras
            captured = self._frame
        finally:
            self._frame = None
        missing = [self.points[k].module for k in ('plan', 'motion') if k not in captured]
        if missing:
            raise TapError(f'the forward pass in the frame at {stamp_ns} ran no '
                           f'{" and no ".join(missing)}: nothing was published')
        self.sink(int(stamp_ns), frame_tensors(captured['plan'], captured['motion'],
                                               **explicit_outputs(**extras)))

    def close(self):
        """Remove the hooks."""
        for handle in self._handles:
            handle.remove()
        self._handles = []

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def as_array(tensor):
    """Return a tensor as a float32 numpy array: a view of a CPU float32 tensor, no copy."""
    if isinstance(tensor, torch.Tensor):
        tensor = tensor.detach()
        if tensor.device.type != 'cpu':
            tensor = tensor.cpu()
        if tensor.dtype != torch.float32:
            tensor = tensor.float()
        return tensor.numpy()
    return np.asarray(tensor, np.float32)


def frame_tensors(plan, motion, **explicit):
    """Return {topic: array} of one frame in the bag layout: plan (d,) or (1, d); motion
    (N_a, N_m, d); explicit: {topic: array} already in the layout (explicit_outputs)."""
    plan, motion = as_array(plan), as_array(motion)
    if motion.ndim != 3:
        raise TapError(f'motion tokens must be (N_a, N_m, d), got shape {motion.shape}')
    plan = plan.reshape(1, -1)
    if plan.shape[1] != motion.shape[2]:
        raise TapError(f'plan token of d = {plan.shape[1]} but motion tokens of d = '
                       f'{motion.shape[2]}')
    n_a, n_m, d = motion.shape
    return {bag.PLAN_TOKEN_TOPIC: plan, bag.MOTION_TOKENS_TOPIC: motion.reshape(n_a * n_m, d),
            **explicit}


def explicit_outputs(plan_waypoints=None, trajectories=None, mode_scores=None,
                     agent_boxes=None):
    """Return {topic: array} of the planner's explicit outputs in the bag layout.

    plan_waypoints (N_T, 2); trajectories (N_a, N_m, N_T, 2); mode_scores (N_a, N_m)
    probabilities; agent_boxes (N_a, 5) x, y, length, width, heading. Any left None is not
    published (the fused monitor then scores the frame by the tokens, or refuses it).
    """
    out = {}
    if plan_waypoints is not None:
        out[bag.PLAN_WAYPOINTS_TOPIC] = as_array(plan_waypoints)
    if trajectories is not None:
        t = as_array(trajectories)
        if t.ndim != 4:
            raise TapError(f'trajectories must be (N_a, N_m, N_T, 2), got shape {t.shape}')
        out[bag.AGENT_TRAJECTORIES_TOPIC] = t.reshape(t.shape[0] * t.shape[1],
                                                      t.shape[2] * t.shape[3])
    if mode_scores is not None:
        out[bag.MODE_SCORES_TOPIC] = as_array(mode_scores)
    if agent_boxes is not None:
        out[bag.AGENT_BOXES_TOPIC] = as_array(agent_boxes).reshape(-1, 5)
    return out


class RosTokenPublisher:
    """A TokenTap sink that publishes each frame as token-contract Images on an rclpy node.

    The explicit outputs go out first and the plan token last, so a monitor that waits for a
    frame's geometry (the fused monitor) has it when the tokens complete the frame.
    """

    ORDER = (bag.PLAN_WAYPOINTS_TOPIC, bag.AGENT_TRAJECTORIES_TOPIC, bag.MODE_SCORES_TOPIC,
             bag.AGENT_BOXES_TOPIC, bag.MOTION_TOKENS_TOPIC, bag.PLAN_TOKEN_TOPIC)

    def __init__(self, node, qos=10, topics=None):
        from sensor_msgs.msg import Image

        self._node, self._qos, self._image = node, qos, Image
        self.topics = dict(topics or {})  # the bag's topic -> the name to publish on
        self._publishers = {}
        self.published = 0

    def publisher(self, topic):
        """Return (creating it on first use) the publisher of a bag topic."""
        if topic not in self._publishers:
            self._publishers[topic] = self._node.create_publisher(
                self._image, self.topics.get(topic, topic), self._qos)
        return self._publishers[topic]

    def __call__(self, stamp_ns, tensors):
        from riskmonitor_ros import tokens

        for topic in sorted(tensors, key=lambda t: self.ORDER.index(t)
                            if t in self.ORDER else -1):
            self.publisher(topic).publish(tokens.array_to_image(tensors[topic], stamp_ns))
        self.published += 1
