"""The token tap on the benchmark world's real planner: exactly its tensors, no copy, errors."""
import numpy as np
import pytest
import torch
from torch import nn

from riskmonitor_ros import bag, tokens
from riskmonitor_ros.planner_tap import (frame_tensors, TapError, TapPoint, TokenTap, UNIAD,
                                         VAD)
from riskmonitor_bench import resources
from riskmonitor_bench.sim.planner import AGENT_FEATURES, load_planner, tap_points


class _Sink:
    def __init__(self):
        self.frames = []

    def __call__(self, stamp_ns, tensors):
        self.frames.append((stamp_ns, tensors))


@pytest.fixture(scope='module')
def planner():
    return load_planner(resources.PLANNER_PATH)[0]


def _inputs(planner, n_agents, seed=0):
    rng = np.random.default_rng(seed)
    ego = torch.from_numpy(rng.normal(size=(1, planner.cfg.ego_features)).astype(np.float32))
    agents = torch.from_numpy(rng.normal(size=(1, n_agents, AGENT_FEATURES)).astype(np.float32))
    return ego, agents, torch.ones(1, n_agents, dtype=torch.bool)


@pytest.mark.parametrize('n_agents', [0, 1, 7])
def test_the_tap_gives_exactly_the_planners_tensors_without_a_copy(planner, n_agents):
    sink = _Sink()
    with TokenTap(planner, **tap_points(planner.cfg), sink=sink) as tap, torch.no_grad():
        planner(*_inputs(planner, 3))  # outside a frame: nothing
        with tap.frame(123_456_789) as extras:
            out = planner(*_inputs(planner, n_agents))
            extras['plan_waypoints'] = out['plan'][0]
    (stamp, tensors), = sink.frames
    assert stamp == 123_456_789
    d, n_m = planner.cfg.d, planner.cfg.n_modes
    plan, motion = tensors[bag.PLAN_TOKEN_TOPIC], tensors[bag.MOTION_TOKENS_TOPIC]
    assert plan.shape == (1, d) and motion.shape == (n_agents * n_m, d)
    assert np.array_equal(plan[0], out['plan_token'][0].numpy())
    assert np.array_equal(motion, out['motion_tokens'][0].reshape(-1, d).numpy())
    assert np.array_equal(tensors[bag.PLAN_WAYPOINTS_TOPIC], out['plan'][0].numpy())
    # Views of the planner's own output tensors: the message is the first copy.
    assert np.shares_memory(plan, out['plan_token'].numpy())
    if n_agents:
        assert np.shares_memory(motion, out['motion_tokens'].numpy())
    for topic, array in tensors.items():  # and each is a valid token-contract message
        decoded = tokens.image_to_array(tokens.array_to_image(array, stamp))
        assert decoded.shape[0] == array.shape[0]
        assert np.array_equal(decoded.ravel(), array.ravel())


def test_hooks_go_when_closed_and_a_frame_without_its_modules_publishes_nothing(planner):
    sink = _Sink()
    tap = TokenTap(planner, **tap_points(planner.cfg), sink=sink)
    with pytest.raises(TapError, match='ran no plan_block and no motion_block'):
        with tap.frame(1):
            pass
    tap.close()
    with torch.no_grad():
        planner(*_inputs(planner, 2))
    assert sink.frames == [] and not planner.plan_block._forward_hooks


def test_a_tap_point_the_model_lacks_or_that_runs_twice_is_one_clear_error(planner):
    with pytest.raises(TapError, match="no submodule 'planning_head.reg_branch'"):
        TokenTap(planner, **UNIAD, sink=_Sink())
    with pytest.raises(TapError, match="no submodule 'pts_bbox_head.ego_fut_decoder'"):
        TokenTap(planner, **VAD, sink=_Sink())
    twice = nn.Sequential(nn.Linear(4, 4))
    net = nn.ModuleDict({'a': twice})
    tap = TokenTap(net, TapPoint('a'), TapPoint('a'), _Sink())
    with pytest.raises(TapError, match='ran twice'), tap.frame(2):
        net['a'](torch.zeros(1, 4))
        net['a'](torch.zeros(1, 4))
    with pytest.raises(TapError, match=r'\(N_a, N_m, d\)'):
        frame_tensors(np.zeros(4), np.zeros((2, 4)))
    with pytest.raises(TapError, match='d = 4 but motion tokens of d = 5'):
        frame_tensors(np.zeros(4), np.zeros((1, 2, 5)))


class _UniADLike(nn.Module):
    """The module names and tensor layouts of UniAD's heads that UNIAD taps (a stand-in)."""

    def __init__(self, d=8):
        super().__init__()
        self.planning_head = nn.Module()
        self.planning_head.reg_branch = nn.Linear(d, 12)
        self.motion_head = nn.Module()
        self.motion_head.motionformer = nn.Identity()

    def forward(self, plan_query, inter_states):
        states = self.motion_head.motionformer(inter_states)
        return self.planning_head.reg_branch(plan_query), states


def test_the_uniad_tap_points_take_the_documented_tensors():
    net, sink = _UniADLike(), _Sink()
    plan_query = torch.randn(1, 1, 8)  # (P, B, D) after attn_module
    inter_states = torch.randn(3, 1, 5, 6, 8)  # (n_dec, B, A + 1 with the ego last, P, D)
    with TokenTap(net, **UNIAD, sink=sink) as tap, tap.frame(7):
        net(plan_query, inter_states)
    tensors = sink.frames[0][1]
    assert np.array_equal(tensors[bag.PLAN_TOKEN_TOPIC], plan_query[0].numpy())
    assert np.array_equal(tensors[bag.MOTION_TOKENS_TOPIC],
                          inter_states[-1, 0, :-1].reshape(-1, 8).numpy())
