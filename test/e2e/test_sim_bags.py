"""Token bags of the benchmark world: contents, metadata, loading, determinism, samples."""
import json
from pathlib import Path

import numpy as np
import pytest
import torch

from riskmonitor_ros import bag, dataset
from riskmonitor_bench import resources
from riskmonitor_bench.sim import generate, scenarios
from riskmonitor_bench.sim.perception import PerceptionConfig

ALL_TOPICS = bag.TOKEN_TOPICS + bag.PREDICTION_TOPICS + (bag.COLLISION_LOSS_STEPS_TOPIC,)
REPO = Path(__file__).resolve().parents[2]


def _generate(path, workers=1, seed=0, runs=1):
    # `runs` runs of the first val scene of every kind.
    scenes = {scenarios.select('val', kind)[0].name: runs for kind in scenarios.KINDS}
    return generate.write_runs_bag(path, generate.scene_run_specs('val', scenes, seed),
                                   resources.PLANNER_PATH, workers=workers, progress=False,
                                   perception=PerceptionConfig(max_agents=3))


def _frames(path):
    return list(bag.iter_frames(path, topics=ALL_TOPICS))


@pytest.fixture(scope='module')
def small_bag(tmp_path_factory):
    path = tmp_path_factory.mktemp('sim') / 'val_all'
    return path, _generate(path)


def test_bag_holds_every_topic_with_consistent_shapes(small_bag):
    path, summary = small_bag
    frames = _frames(path)
    assert len(frames) == summary['frames'] > 0
    for frame in frames:
        t = frame.tensors
        n_a = t[bag.AGENT_BOXES_TOPIC].shape[0]
        assert n_a <= 3
        assert t[bag.PLAN_TOKEN_TOPIC].shape == (1, 256)
        assert t[bag.MOTION_TOKENS_TOPIC].shape == (n_a * 6, 256)
        assert t[bag.COLLISION_LOSS_TOPIC].shape == (1, 1)
        steps = t[bag.COLLISION_LOSS_STEPS_TOPIC]
        assert steps.shape == (1, 6) and (steps >= 0).all()
        assert float(steps.sum()) == pytest.approx(float(t[bag.COLLISION_LOSS_TOPIC][0, 0]),
                                                   rel=1e-5, abs=1e-6)
        assert t[bag.PLAN_WAYPOINTS_TOPIC].shape == (6, 2)
        assert t[bag.AGENT_TRAJECTORIES_TOPIC].shape == (n_a * 6, 12)
        assert t[bag.MODE_SCORES_TOPIC].shape == (n_a, 6)
        assert np.allclose(t[bag.MODE_SCORES_TOPIC].sum(1), 1.0, atol=1e-4)
        assert t[bag.AGENT_BOXES_TOPIC].shape == (n_a, 5)


def test_custom_data_records_planner_and_runs(small_bag):
    path, summary = small_bag
    custom = bag.read_info(path).custom_data
    assert custom[bag.META_PLANNER] == generate.PLANNER_NAME
    assert (custom[bag.META_D], custom[bag.META_N_MODES]) == ('256', '6')
    config = json.loads(custom[generate.META_PLANNER_CONFIG])
    assert config['model']['d'] == 256 and config['perception']['max_agents'] == 3
    runs = json.loads(custom[generate.META_RUNS])
    assert [r['run'] for r in runs] == list(range(4))
    assert [r['scenario_type'] for r in runs] == ['stationary', 'frontal', 'side', 'nominal']
    stamps = [f.stamp_ns for f in _frames(path)]
    for r in runs:
        inside = [s for s in stamps if r['start_ns'] <= s <= r['end_ns']]
        assert len(inside) == r['frames']
        assert np.all(np.diff(inside) == 500_000_000)
    assert sum(r['collision_frames'] for r in runs) == summary['collision_frames']


def test_loads_as_a_dataset_with_one_sequence_per_run(small_bag):
    path, summary = small_bag
    data = dataset.load_dataset([path])
    assert len(data) == summary['frames']
    assert np.unique(data.sequence).size == 4
    assert int(data.labels.sum()) == summary['collision_frames']
    # A subset holds exactly those frames: the same padded batch as indexing the whole set.
    index = np.array([len(data) - 1, 0, len(data) // 2])
    part = data.subset(index)
    for whole, sub in zip(data.batch(index), part.batch(np.arange(index.size))):
        assert torch.equal(whole, sub)
    np.testing.assert_array_equal(part.stamp_ns, data.stamp_ns[index])


def test_same_seed_gives_identical_bags_whatever_the_workers(small_bag, tmp_path):
    path, _ = small_bag
    _generate(tmp_path / 'again', workers=2)
    _generate(tmp_path / 'other', seed=1)
    reference = _frames(path)
    again = _frames(tmp_path / 'again')
    assert len(again) == len(reference)
    for a, b in zip(reference, again):
        assert a.stamp_ns == b.stamp_ns
        for topic in ALL_TOPICS:
            assert np.array_equal(a.tensors[topic], b.tensors[topic]), topic
    other = _frames(tmp_path / 'other')
    assert not all(np.array_equal(a.tensors[bag.PLAN_TOKEN_TOPIC],
                                  b.tensors[bag.PLAN_TOKEN_TOPIC])
                   for a, b in zip(reference, other))


@pytest.mark.parametrize('name', ['sample_train', 'sample_test'])
def test_committed_sample_bags_are_sim_bags_of_disjoint_scenes(name):
    path = REPO / 'bags' / name
    custom = bag.read_info(path).custom_data
    assert custom[bag.META_PLANNER] == generate.PLANNER_NAME
    runs = json.loads(custom[generate.META_RUNS])
    assert {r['scenario_type'] for r in runs} == {'stationary', 'frontal', 'side', 'nominal'}
    data = dataset.load_dataset([path])
    assert 0 < data.labels.sum() < len(data)
    other = 'sample_test' if name == 'sample_train' else 'sample_train'
    other_runs = json.loads(bag.read_info(REPO / 'bags' / other).custom_data[generate.META_RUNS])
    assert not {r['scene'] for r in runs} & {r['scene'] for r in other_runs}


def test_sim_run_brakes_with_a_checkpoint_through_the_nodes_policy(tmp_path):
    # The same stationary runs with and without the default checkpoint braking: braking
    # happens, never makes a run collide that did not collide without it, and takes speed off
    # every impact (the default world's stack perceives the obstacle late: in these runs the
    # brake comes two frames before the impact, too late to stop).
    from riskmonitor_ros.cli.main import main as riskmonitor

    summaries = {}
    for name, extra in (('alone', []),
                        ('braked', ['--brake-checkpoint', str(resources.DEFAULT_CHECKPOINT)])):
        out = tmp_path / f'{name}.json'
        assert riskmonitor(['sim', 'run', '--split', 'test', '--set', 'stationary', '--runs',
                            '4', '--workers', '1', '--quiet', '--json', str(out), *extra]) == 0
        summaries[name] = json.loads(out.read_text())
    alone, braked = (summaries[k]['runs_table'] for k in ('alone', 'braked'))
    assert [r['seed'] for r in alone] == [r['seed'] for r in braked]
    assert sum(r['brake_frames'] for r in alone) == 0
    assert sum(r['brake_frames'] for r in braked) > 0
    for a, b in zip(alone, braked):
        assert b['collided'] <= a['collided'], a['scene']
        if a['collided'] and b['collided']:
            assert b['impact_speed'] < a['impact_speed'], a['scene']
    assert all(r['impact_speed'] > 0 for r in alone if r['collided'])


def test_a_bag_of_the_same_runs_is_reused_and_any_difference_regenerates(tmp_path):
    path, few = tmp_path / 'val_critical', PerceptionConfig(max_agents=3)
    made = generate.generate_bag(path, 'val', 'critical', 2, resources.PLANNER_PATH, 0, 1,
                                 progress=False, perception=few)
    mcap = next(path.glob('*.mcap'))
    written = mcap.stat().st_mtime_ns
    kept = generate.generate_bag(path, 'val', 'critical', 2, resources.PLANNER_PATH, 0, 1,
                                 overwrite=True, progress=False, perception=few, reuse=True)
    assert kept['reused'] and mcap.stat().st_mtime_ns == written
    assert {k: kept[k] for k in ('runs', 'frames', 'collision_frames', 'by_type')} == {
        k: made[k] for k in ('runs', 'frames', 'collision_frames', 'by_type')}
    same = dict(split='val', set_name='critical', n_runs=2, planner_path=resources.PLANNER_PATH,
                seed=0, perception=few)
    assert generate.existing_bag_summary(path, **same) is not None
    for change in (dict(n_runs=3), dict(seed=1), dict(split='test'), dict(set_name='all'),
                   dict(perception=PerceptionConfig(max_agents=4)),
                   dict(perception=None)):
        assert generate.existing_bag_summary(path, **{**same, **change}) is None, change
    assert generate.existing_bag_summary(tmp_path / 'nothing', **same) is None
    again = generate.generate_bag(path, 'val', 'critical', 3, resources.PLANNER_PATH, 0, 1,
                                  overwrite=True, progress=False, perception=few, reuse=True)
    assert 'reused' not in again and again['runs'] == 3
