"""Offline scoring with a fused monitor (fused_scoring, bag_scoring) decides as the node does: a
frame with the planner's geometry gets the stacker's risk and brakes at the fusion's threshold,
one without it the tokens' risk and threshold, and says which; one process or workers alike."""
import csv

import numpy as np
import pytest
import torch

from riskmonitor_ros import (bag, bag_parts, bag_scoring, fused_scoring, fusion,
                             scoring_workers, synthetic)
from riskmonitor_ros.brake import BrakePolicy, BrakeSettings
from riskmonitor_ros.checkpoint import load_checkpoint, save_checkpoint
from riskmonitor_ros.model import build_model, ModelConfig

D, N_MODES, N_STEPS = 32, 6, 6
# A fusion that leans on RBD over every mode: a frame with an agent on the plan is risky.
FUSION = fusion.Fusion(weights=[0.5, 3.0, 0.0, 0.0], bias=-1.0, mean=[0.0] * 4,
                       std=[1.0] * 4, sigma0=1.0, threshold=0.6)
SETTINGS = BrakeSettings(threshold=0.45, min_hold_s=0.3)


def _geometry(n_agents, rng):
    """Return {topic: array} of a straight plan and agents ahead, some of them on the plan."""
    plan = np.stack([np.arange(1, N_STEPS + 1) * 5.0, np.zeros(N_STEPS)], 1)
    y = rng.choice([0.0, 20.0], n_agents)
    boxes = np.stack([15.0 + 5 * np.arange(n_agents), y, np.full(n_agents, 4.5),
                      np.full(n_agents, 1.9), np.zeros(n_agents)], 1).reshape(-1, 5)
    trajectories = np.tile(boxes[:, None, None, :2], (1, N_MODES, N_STEPS, 1))
    arrays = {fusion.WAYPOINTS: plan,
              fusion.TRAJECTORIES: trajectories.reshape(n_agents * N_MODES, N_STEPS * 2),
              fusion.MODE_SCORES: np.full((n_agents, N_MODES), 1 / N_MODES),
              fusion.BOXES: boxes}
    return {fused_scoring.TOPICS[k]: a.astype(np.float32) for k, a in arrays.items()}


def _write(path, without=(), bad=(), chunk_size=None, sequences=6):
    """Write a token bag with geometry topics, but none for the frames numbered in `without`
    and boxes of one agent too many for those in `bad`."""
    spec = synthetic.SyntheticSpec(d=D, n_modes=N_MODES, sequences=sequences,
                                   frames_per_sequence=10, seed=4)
    rng = np.random.default_rng(0)
    kwargs = {} if chunk_size is None else {'chunk_size': chunk_size}
    with bag.BagWriter(path, custom_data={bag.META_N_MODES: str(N_MODES)},
                       **kwargs) as writer:
        for i, (stamp, tensors) in enumerate(synthetic.generate_frames(spec)):
            n_agents = tensors[bag.MOTION_TOKENS_TOPIC].shape[0] // N_MODES
            if i not in without:
                tensors.update(_geometry(n_agents + (i in bad), rng))
            writer.write_frame(stamp, tensors)
    return path


@pytest.fixture(scope='module')
def model(tmp_path_factory):
    torch.manual_seed(0)
    path = tmp_path_factory.mktemp('fused') / 'fused.safetensors'
    cfg = ModelConfig(d=D, n_modes=N_MODES, n_members=3, n_heads=4, ffn_dim=32, hidden_dim=16)
    save_checkpoint(path, build_model(cfg), 0.5, {'fusion': FUSION.to_dict()})
    return load_checkpoint(path)


@pytest.fixture(scope='module')
def mixed(tmp_path_factory):
    # Frames 3, 4 and 17 have no geometry; chunks small enough to read in parts.
    return _write(tmp_path_factory.mktemp('mixed') / 'mixed', without={3, 4, 17},
                  chunk_size=20_000)


def _inputs(record, required=False):
    return fused_scoring.GeometryInputs(record.fusion, N_MODES, required)


def _node(tokens_only, path):
    """Return (risks, fused, brakes) as the node computes them frame by frame (node._score)."""
    geometry = {f.stamp_ns: f for f in bag.iter_frames(path, bag.PREDICTION_TOPICS)}
    policy = BrakePolicy(SETTINGS)
    risks, fused, brakes = [], [], []
    for stamp, token_risk, n_agents in zip(tokens_only.stamp_ns.tolist(),
                                           tokens_only.risk.tolist(),
                                           tokens_only.n_agents.tolist()):
        risk, threshold = token_risk, None
        if stamp in geometry:
            frame = fusion.check_geometry(
                {k: geometry[stamp].tensors[t] for k, t in fused_scoring.TOPICS.items()},
                N_MODES, stamp, n_agents=n_agents)
            risk = float(FUSION.score(np.array([token_risk]), [frame])[0])
            threshold = FUSION.threshold
        risks.append(risk)
        fused.append(threshold is not None)
        brakes.append(policy.update(risk, stamp * 1e-9, threshold))
    return np.array(risks), np.array(fused), np.array(brakes)


def test_fused_frames_score_and_brake_as_the_node(model, mixed):
    net, record = model
    tokens_only = bag_scoring.score_bag(net, mixed, SETTINGS, 16, 'fp32')
    scored = bag_scoring.score_bag(net, mixed, SETTINGS, 16, 'fp32', geometry=_inputs(record))
    risks, fused, brakes = _node(tokens_only, mixed)
    np.testing.assert_array_equal(scored.fused, fused)
    assert (~fused).sum() == 3 and fused.sum() == 57
    np.testing.assert_array_equal(scored.token_risk, tokens_only.risk)
    np.testing.assert_allclose(scored.risk, risks, rtol=1e-6, atol=0)  # float32 of the node's
    np.testing.assert_array_equal(scored.risk[~fused], tokens_only.risk[~fused])
    np.testing.assert_array_equal(scored.brake, brakes)
    assert brakes.any() and not brakes.all()
    assert not np.array_equal(scored.brake, tokens_only.brake)  # the fusion's threshold counts
    for name in ('stamp_ns', 'sequence', 'n_agents', 'member_risk', 'collision_loss'):
        np.testing.assert_array_equal(getattr(scored, name), getattr(tokens_only, name))


def test_workers_fuse_as_one_process(model, mixed):
    net, record = model
    assert bag_parts.chunk_ranges(mixed, 2) is not None  # read in two parts
    one = scoring_workers.score_bags(net, [mixed, mixed], SETTINGS, 16, 'fp32', workers=1,
                                     geometry=_inputs(record))
    two = scoring_workers.score_bags(net, [mixed, mixed], SETTINGS, 16, 'fp32', workers=2,
                                     geometry=_inputs(record))
    for a, b in zip(one, two):
        for name in ('stamp_ns', 'sequence', 'fused', 'brake'):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name), name)
        # A frame a chunk edge cuts is scored in another batch, whose GEMMs round a little
        # apart (test_bag_parts); the fusion then runs alike on the whole bag.
        for name in ('risk', 'token_risk'):
            np.testing.assert_allclose(getattr(a, name), getattr(b, name), atol=1e-6, rtol=0)


def test_without_geometry_every_frame_is_scored_by_the_tokens(model, tmp_path):
    net, record = model
    path = _write(tmp_path / 'bare', without=set(range(60)))
    assert fused_scoring.missing_topics(bag.read_info(path)) == list(bag.PREDICTION_TOPICS)
    tokens_only = bag_scoring.score_bag(net, path, SETTINGS, 16, 'fp32')
    scored = bag_scoring.score_bag(net, path, SETTINGS, 16, 'fp32', geometry=_inputs(record))
    assert not scored.fused.any()
    np.testing.assert_array_equal(scored.risk, tokens_only.risk)
    np.testing.assert_array_equal(scored.brake, tokens_only.brake)
    with pytest.raises(bag.BagError, match='bare: no /planner/plan_waypoints'):
        fused_scoring.check_required(path, bag.read_info(path))


def test_required_refuses_a_frame_without_geometry(model, mixed):
    net, record = model
    with pytest.raises(bag.BagError, match=r'mixed: 3 of 60 frames have no planner geometry '
                                           r'.* the first at stamp \d+; --geometry required'):
        bag_scoring.score_bag(net, mixed, SETTINGS, 16, 'fp32', geometry=_inputs(record, True))
    fused_scoring.check_required(mixed, bag.read_info(mixed))  # it has the topics


def test_malformed_geometry_names_bag_topic_and_stamp(model, tmp_path):
    net, record = model
    path = _write(tmp_path / 'bad', bad={5})
    with pytest.raises(bag.BagError, match=r'bad: .*/planner/agent_boxes.*motion tokens hold'):
        bag_scoring.score_bag(net, path, SETTINGS, 16, 'fp32', geometry=_inputs(record))


def test_csv_and_summary_say_what_scored_each_frame(model, mixed, tmp_path):
    net, record = model
    scored = bag_scoring.score_bag(net, mixed, SETTINGS, 16, 'fp32', geometry=_inputs(record))
    bag_scoring.write_csv([scored], tmp_path / 'fused.csv')
    with open(tmp_path / 'fused.csv', newline='') as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0])[5:8] == ['risk', 'token_risk', 'inputs']
    assert [r['inputs'] for r in rows] == np.where(scored.fused, 'tokens+geometry',
                                                   'tokens').tolist()
    assert [float(r['token_risk']) for r in rows] == pytest.approx(scored.token_risk, abs=1e-6)
    summary = bag_scoring.summarize([scored])
    assert summary['all']['inputs'] == summary['bags'][0]['inputs'] == {
        'tokens+geometry': 57, 'tokens': 3}
    plain = bag_scoring.score_bag(net, mixed, SETTINGS, 16, 'fp32')
    bag_scoring.write_csv([plain], tmp_path / 'plain.csv')
    header = (tmp_path / 'plain.csv').read_text().splitlines()[0]
    assert header == ('bag,stamp_ns,sequence,n_agents,label,risk,member_0_risk,member_1_risk,'
                      'member_2_risk,brake,shift_score,shifted')
    assert 'inputs' not in bag_scoring.summarize([plain])['all']
