"""Planner output shapes, featurization, MC Dropout and the self-describing weights file."""
import shutil

import numpy as np
import pytest
import torch

from riskmonitor_bench import resources
from riskmonitor_bench.sim.episode import infer
from riskmonitor_bench.sim.perception import PerceivedScene
from riskmonitor_bench.sim.planner import (COMMANDS, featurize, load_planner, Planner,
                                           PlannerConfig, save_planner)


@pytest.fixture(scope='module')
def model():
    torch.manual_seed(0)
    return Planner(PlannerConfig()).eval()


def _scene(n):
    rng = np.random.default_rng(n)
    boxes = np.c_[rng.uniform(-20, 60, (n, 2)), np.tile([5.0, 2.0], (n, 1)),
                  rng.uniform(-3, 3, n)]
    return PerceivedScene(boxes, rng.normal(0, 5, (n, 2)), np.arange(n))


def _route():
    return np.c_[np.arange(1, 11) * 5.0, np.zeros(10)]


@pytest.mark.parametrize('n_agents', [0, 1, 7])
def test_outputs_have_the_real_planners_shapes(model, n_agents):
    scene = _scene(n_agents)
    out = infer(model, *featurize(scene, 10.0, 12.0, _route()), scene)
    assert out.plan_token.shape == (256,)
    assert out.motion_tokens.shape == (n_agents, 6, 256)
    assert out.plan_waypoints.shape == (6, 2)
    assert out.trajectories.shape == (n_agents, 6, 6, 2)
    assert out.mode_scores.shape == (n_agents, 6)
    assert np.allclose(out.mode_scores.sum(-1), 1.0, atol=1e-5)
    assert out.agent_boxes.shape == (n_agents, 5)
    assert np.isfinite(out.plan_token).all()


def test_padding_does_not_change_a_frames_outputs(model):
    scene = _scene(3)
    ego, agents = featurize(scene, 10.0, 12.0, _route())
    padded = np.zeros((5, agents.shape[1]), np.float32)
    padded[:3] = agents
    mask = torch.tensor([[True, True, True, False, False]])
    with torch.no_grad():
        a = model(torch.from_numpy(ego)[None], torch.from_numpy(agents)[None],
                  torch.ones(1, 3, dtype=torch.bool))
        b = model(torch.from_numpy(ego)[None], torch.from_numpy(padded)[None], mask)
    assert torch.allclose(a['plan'], b['plan'], atol=1e-5)
    assert torch.allclose(a['motion_tokens'], b['motion_tokens'][:, :3], atol=1e-5)


def test_featurize_encodes_the_route_command():
    left = np.c_[np.arange(1, 11) * 3.0, (np.arange(1, 11) * 1.2) ** 2]
    ego, agents = featurize(_scene(0), 5.0, 8.0, left)
    assert ego[2:2 + len(COMMANDS)].tolist() == [0.0, 1.0, 0.0]
    assert agents.shape == (0, 9)


def test_plan_head_dropout_gives_mc_samples(model):
    scene = _scene(2)
    ego, agents = (torch.from_numpy(x)[None] for x in featurize(scene, 10.0, 12.0, _route()))
    mask = torch.ones(1, 2, dtype=torch.bool)
    model.plan_head.train()  # MC Dropout: dropout on at inference, in the plan head only
    with torch.no_grad():
        samples = [model(ego, agents, mask) for _ in range(2)]
    model.eval()
    assert not torch.equal(samples[0]['plan'], samples[1]['plan'])
    assert torch.equal(samples[0]['plan_token'], samples[1]['plan_token'])


def test_weights_round_trip_as_float16_and_refuse_tampering(model, tmp_path):
    path = tmp_path / 'p.safetensors'
    save_planner(path, model, {'note': 'test'})
    loaded, info = load_planner(path)
    assert info['note'] == 'test' and loaded.cfg == model.cfg
    for (name, a), b in zip(model.state_dict().items(), loaded.state_dict().values()):
        assert b.dtype == torch.float32
        assert torch.allclose(a, b, atol=1e-2, rtol=1e-2), name
    data = bytearray(path.read_bytes())
    data[-10] ^= 0xFF
    path.write_bytes(bytes(data))
    with pytest.raises(ValueError, match='SHA-256'):
        load_planner(path)


def test_shipped_planner_loads_and_is_a_few_mb():
    model, info = load_planner(resources.PLANNER_PATH)
    assert (model.cfg.d, model.cfg.n_modes, model.cfg.n_steps) == (256, 6, 6)
    assert resources.PLANNER_PATH.stat().st_size < 8 * 2**20
    assert 'log' in info


def test_a_regeneration_installs_its_planner_as_the_bundled_one_of_its_perception(
        tmp_path, monkeypatch):
    # A `uniad` regeneration's planner replaces the bundled uniad planner, never the ideal one.
    from riskmonitor_bench.sim import pipeline
    out, bundled = tmp_path / 'regen', tmp_path / 'bundled'
    (out / 'samples' / 'sample_test').mkdir(parents=True)
    (out / 'samples' / 'sample_test' / 'x.mcap').write_bytes(b'bag')
    (out / 'default_riskmonitor.safetensors').write_bytes(b'checkpoint')
    shutil.copyfile(resources.PLANNERS['uniad'], out / 'planner.safetensors')
    bundled.mkdir()
    for profile in ('ideal', 'uniad'):
        (bundled / profile).write_bytes(profile.encode())
        monkeypatch.setitem(resources.PLANNERS, profile, bundled / profile)
    monkeypatch.setattr(pipeline, 'DEFAULT_CHECKPOINT', bundled / 'checkpoint')
    monkeypatch.setattr(pipeline, 'SOURCE_BAGS', bundled / 'bags')
    pipeline.install_artefacts(out)
    assert (bundled / 'ideal').read_bytes() == b'ideal'
    assert (bundled / 'uniad').read_bytes() == (out / 'planner.safetensors').read_bytes()
    assert (bundled / 'checkpoint').read_bytes() == b'checkpoint'
    assert (bundled / 'bags' / 'sample_test' / 'x.mcap').read_bytes() == b'bag'


def test_the_bundled_checkpoint_and_sample_bags_are_of_one_world():
    # Their tokens are those of the default world's planner; a checkpoint reads no other
    # planner's tokens, so the sim verbs' default perception must be that world too.
    import json

    from riskmonitor_ros import bag
    from riskmonitor_ros.checkpoint import read_checkpoint_info
    from riskmonitor_bench.sim.generate import META_PLANNER_CONFIG
    model, info = load_planner(resources.DEFAULT_PLANNER)
    assert resources.DEFAULT_PLANNER == resources.planner_for(resources.DEFAULT_PERCEPTION)
    for sample in ('sample_train', 'sample_test'):
        custom = bag.read_info(resources.SOURCE_BAGS / sample).custom_data
        made_by = json.loads(custom[META_PLANNER_CONFIG])
        assert made_by['weights_sha256'] == info['weights_sha256'], sample
        assert made_by['perception']['profile'] == resources.DEFAULT_PERCEPTION, sample
    cfg = read_checkpoint_info(resources.DEFAULT_CHECKPOINT).config
    assert (cfg.d, cfg.n_modes) == (model.cfg.d, model.cfg.n_modes)


def test_only_a_regeneration_of_the_bundled_world_installs(tmp_path):
    # Refused at once, before hours of runs, and nothing is written.
    from riskmonitor_bench.sim import pipeline
    from riskmonitor_bench.sim.perception import perception_profile, PlannerPerceptionError
    other = next(p for p in resources.PLANNERS if p != resources.DEFAULT_PERCEPTION)
    with pytest.raises(PlannerPerceptionError, match=f'not {other!r}'):
        pipeline.regenerate(tmp_path / 'regen', install=True, perception=perception_profile(other))
    assert not (tmp_path / 'regen').exists()
