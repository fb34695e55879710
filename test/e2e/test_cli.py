"""End to end: `riskmonitor train` and `eval` on generated token bags, and their bad input; the
fused monitor trained, evaluated and scored (`score`) on the sample bags."""
import contextlib
import csv
import io
import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest
import torch
from sklearn.metrics import average_precision_score, roc_auc_score

from riskmonitor_ros import bag, bag_scoring, dataset, recipe, synthetic, tokens
from riskmonitor_ros.brake import BrakeSettings
from riskmonitor_ros.checkpoint import load_checkpoint, read_checkpoint_info, save_checkpoint
from riskmonitor_ros.model import build_model, ModelConfig
from riskmonitor_ros.cli.main import main
from riskmonitor_ros.resources import SOURCE_BAGS

D = 32  # a small planner keeps the tests fast; the code path is the d = 256 one


def _spec(**kw):
    return synthetic.SyntheticSpec(**{'d': D, 'frames_per_sequence': 4, **kw})


@pytest.fixture(scope='module')
def bags(tmp_path_factory):
    root = tmp_path_factory.mktemp('bags')
    synthetic.write_bag(root / 'train', _spec(sequences=300, seed=1))
    synthetic.write_bag(root / 'test', _spec(sequences=60, seed=2))
    return root


@pytest.fixture(scope='module')
def trained(bags, tmp_path_factory):
    ckpt = tmp_path_factory.mktemp('ckpt') / 'rm.safetensors'
    assert main(['train', str(bags / 'train'), '--out', str(ckpt), '--epochs', '12',
                 '--quiet']) == 0
    return ckpt


def test_train_writes_a_self_describing_checkpoint(trained):
    record = read_checkpoint_info(trained)
    assert (record.config.model, record.config.d, record.config.n_modes,
            record.config.n_members) == ('riskmonitor', D, 6, 4)
    assert 0.0 < record.threshold < 1.0
    data = record.info['data']
    assert data['train_frames'] + data['val_frames'] == 1200
    assert data['fingerprint'].startswith('sha256:')
    assert 'auroc' in record.info['validation']


def test_trained_model_beats_chance_on_held_out_drives(trained, bags, tmp_path, capsys):
    out_json, out_csv = tmp_path / 'm.json', tmp_path / 'p.csv'
    assert main(['eval', str(trained), str(bags / 'test'), '--json', str(out_json),
                 '--predictions', str(out_csv), '--quiet']) == 0
    assert 'AUROC' in capsys.readouterr().out
    report = json.loads(out_json.read_text())
    with open(out_csv) as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == report['frames'] == 240
    labels = np.array([int(r['label']) for r in rows])
    risks = np.array([float(r['risk']) for r in rows])
    # The label in the CSV is the bag's collision loss > 0, frame by frame.
    truth = [f.tensors[bag.COLLISION_LOSS_TOPIC][0, 0] > 0
             for f in bag.iter_frames(bags / 'test')]
    assert labels.tolist() == [int(t) for t in truth]
    assert report['auroc'] == pytest.approx(roc_auc_score(labels, risks), abs=1e-6)
    assert report['ap'] == pytest.approx(average_precision_score(labels, risks), abs=1e-6)
    assert report['auroc'] > 0.8, report  # chance is 0.5
    assert report['ap'] > 2 * report['positive_rate'], report


def test_lpfcn_and_auto_ensemble(bags, tmp_path, capsys):
    lp = tmp_path / 'lp.safetensors'
    assert main(['train', str(bags / 'train'), '--out', str(lp), '--model', 'lpfcn',
                 '--epochs', '2', '--quiet']) == 0
    assert read_checkpoint_info(lp).config.model == 'lpfcn'
    auto = tmp_path / 'auto.safetensors'
    assert main(['train', str(bags / 'train'), '--out', str(auto), '--ensemble', 'auto',
                 '--epochs', '1', '--mixup-alpha', '0', '--quiet']) == 0
    record = read_checkpoint_info(auto)
    tried = record.info['ensemble_selection_val_ap']
    assert sorted(map(int, tried)) == [1, 2, 3, 4, 6, 12]
    assert record.config.n_members == int(max(tried, key=tried.get))


def _error(capsys, argv):
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 1, err
    assert err.count('\n') == 1, err  # one clear line, no traceback
    return err


def test_existing_output_is_not_overwritten(trained, bags, capsys):
    before = trained.read_bytes()
    err = _error(capsys, ['train', str(bags / 'train'), '--out', str(trained), '--quiet'])
    assert 'exists' in err and trained.read_bytes() == before


def test_corrupt_and_truncated_bags_name_the_file(bags, trained, tmp_path, capsys):
    corrupt = tmp_path / 'corrupt'
    shutil.copytree(bags / 'test', corrupt)
    mcap_file = corrupt / 'test_0.mcap'
    raw = bytearray(mcap_file.read_bytes())
    raw[len(raw) // 3] ^= 0xFF
    mcap_file.write_bytes(bytes(raw))
    err = _error(capsys, ['eval', str(trained), str(corrupt), '--quiet'])
    assert 'test_0.mcap' in err
    truncated = tmp_path / 'truncated'
    shutil.copytree(bags / 'test', truncated)
    mcap_file = truncated / 'test_0.mcap'
    mcap_file.write_bytes(mcap_file.read_bytes()[:mcap_file.stat().st_size // 2])
    err = _error(capsys, ['train', str(truncated), '--out', str(tmp_path / 'x.safetensors'),
                          '--quiet'])
    assert 'test_0.mcap' in err and 'truncated' in err
    assert not (tmp_path / 'x.safetensors').exists()
    # A killed writer leaves no metadata.yaml either; --allow-truncated uses the chunks written.
    killed = tmp_path / 'killed'
    with bag.BagWriter(killed, custom_data={'riskmonitor.n_modes': '6'},
                       chunk_size=16 * 1024) as writer:
        for stamp, tensors in synthetic.generate_frames(_spec(sequences=60, seed=2)):
            writer.write_frame(stamp, tensors)
    (killed / 'metadata.yaml').unlink()
    mcap_file = killed / 'killed_0.mcap'
    mcap_file.write_bytes(mcap_file.read_bytes()[:mcap_file.stat().st_size // 2])
    err = _error(capsys, ['eval', str(trained), str(killed), '--quiet'])
    assert 'truncated' in err and 'allow' in err
    code = main(['eval', str(trained), str(killed), '--allow-truncated', '--quiet',
                 '--json', str(tmp_path / 'partial.json')])
    assert code == 0
    err = capsys.readouterr().err
    assert 'truncated' in err and 'frames before the cut' in err
    frames = json.loads((tmp_path / 'partial.json').read_text())['frames']
    assert 0 < frames < 240


def test_mismatched_planner_is_refused(trained, tmp_path, capsys):
    other = tmp_path / 'wide'
    synthetic.write_bag(other, _spec(d=2 * D, sequences=3))
    err = _error(capsys, ['eval', str(trained), str(other), '--quiet'])
    assert 'wide' in err and f'd = {2 * D}' in err
    modes = tmp_path / 'modes'
    synthetic.write_bag(modes, _spec(n_modes=3, sequences=3))
    err = _error(capsys, ['eval', str(trained), str(modes), '--quiet'])
    assert 'N_m = 3' in err


def test_nan_token_names_file_topic_and_stamp(tmp_path, capsys):
    path = tmp_path / 'nan'
    stamp = 1_700_000_000_000_000_000
    plan = tokens.array_to_image_dict(np.zeros((1, D), np.float32), stamp)
    plan['data'] = np.r_[np.zeros(D - 1), np.nan].astype('<f4').tobytes()
    with bag.BagWriter(path, custom_data={'riskmonitor.n_modes': '6'}) as writer:
        writer.write_message(bag.PLAN_TOKEN_TOPIC, bag.IMAGE_TYPE, plan, stamp)
        writer.write_array(bag.MOTION_TOKENS_TOPIC, np.zeros((0, D)), stamp)
        writer.write_array(bag.COLLISION_LOSS_TOPIC, [[0.0]], stamp)
    err = _error(capsys, ['train', str(path), '--out', str(tmp_path / 'c.safetensors'),
                          '--quiet'])
    assert 'nan_0.mcap' in err and bag.PLAN_TOKEN_TOPIC in err and str(stamp) in err
    assert 'non-finite' in err


def test_tampered_checkpoint_is_refused(trained, bags, tmp_path, capsys):
    bad = tmp_path / 'bad.safetensors'
    raw = bytearray(trained.read_bytes())
    raw[-10] ^= 0x01
    bad.write_bytes(bytes(raw))
    err = _error(capsys, ['eval', str(bad), str(bags / 'test'), '--quiet'])
    assert 'bad.safetensors' in err and 'SHA-256' in err


def test_incomplete_frames_are_reported(bags, tmp_path, capsys):
    path = tmp_path / 'partial'
    frames = list(synthetic.generate_frames(_spec(sequences=40, seed=3)))
    with bag.BagWriter(path, custom_data={'riskmonitor.n_modes': '6'}) as writer:
        for i, (stamp, tensors) in enumerate(frames):
            if i == 5:
                tensors = {k: v for k, v in tensors.items() if k != bag.COLLISION_LOSS_TOPIC}
            writer.write_frame(stamp, tensors)
    code = main(['train', str(path), '--out', str(tmp_path / 'p.safetensors'), '--epochs', '1',
                 '--quiet'])
    err = capsys.readouterr().err
    assert code == 0
    assert '1 incomplete frames not used' in err and bag.COLLISION_LOSS_TOPIC in err


def test_console_script_help():
    out = subprocess.run([sys.executable, '-m', 'riskmonitor_ros.cli.main', 'train', '--help'],
                         capture_output=True, text=True, check=True).stdout
    assert '--ensemble' in out and '(default: 4)' in out


def test_a_verb_loads_its_own_module_only_and_the_ros_tools_start_without_torch():
    # replay, record and watch are started in every launch and test: torch (seconds of CPU at
    # import) is for the verbs that run a model, and `riskmonitor --help` still lists them all.
    code = """if True:
        import sys
        from riskmonitor_ros.cli.main import main
        for verb in ('replay', 'record', 'watch'):
            try:
                main([verb, '--help'])
            except SystemExit as done:
                assert done.code == 0
        print('TORCH' if 'torch' in sys.modules else 'NO TORCH')
        print(sorted(m for m in sys.modules if m.startswith('riskmonitor_ros.cli.')))
        main(['--help'])"""
    result = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                            timeout=120)
    out = result.stdout
    assert result.returncode == 0, result.stderr
    assert 'usage: riskmonitor replay' in out and 'usage: riskmonitor watch' in out
    assert 'NO TORCH' in out
    assert "'riskmonitor_ros.cli.replay'" in out and "'riskmonitor_ros.cli.train'" not in out
    verbs = out.split('usage: riskmonitor [-h] VERB')[1]  # the last, whole help lists every verb
    for verb in ('train', 'eval', 'export', 'score', 'watch', 'replay', 'record', 'demo',
                 'sim', 'bench'):
        assert f'\n    {verb} ' in verbs, verb


@pytest.mark.parametrize('verb', [('score',), ('sim', 'run'), ('sim', 'regenerate'),
                                  ('bench', 'paper')])
def test_help_shows_defaults_but_never_none(verb, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main([*verb, '--help'])
    out = capsys.readouterr().out
    assert exit_info.value.code == 0
    assert '(default: ' in out  # real defaults are shown
    assert '(default: None)' not in out  # a None default's help says what happens instead


@pytest.mark.parametrize('verb', [('sim', 'run', '--runs', '1'),
                                  ('bench', 'paper', '--quick', '--out', 'unused')])
def test_benchmark_world_without_its_extra_is_one_clear_error(verb, without_sim_extra, tmp_path):
    result = subprocess.run([sys.executable, '-m', 'riskmonitor_ros.cli.main', *verb],
                            env=without_sim_extra(os.environ), cwd=tmp_path,
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 1
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and 'Traceback' not in result.stderr, result.stderr
    assert "'sim' extra" in lines[0]
    assert any(f"package '{name}'" in lines[0] for name in without_sim_extra.packages), lines[0]
    assert "pip install -e '.[sim]'" in lines[0]
    assert not (tmp_path / 'unused').exists()  # nothing was started


def test_eval_reports_auroc_per_time_to_collision_horizon(tmp_path, capsys):
    # A bag whose frames carry per-step losses (as the benchmark world's), a checkpoint with
    # 1, 2 and 3 s horizons: eval reports each horizon's frames, collisions and AUROC.
    rng = np.random.default_rng(0)
    d, n_modes, steps = 16, 3, []
    custom = {bag.META_D: str(d), bag.META_N_MODES: str(n_modes)}
    with bag.BagWriter(tmp_path / 'steps', custom_data=custom) as w:
        for i in range(40):
            step = np.zeros(6, np.float32)
            if i % 3:  # two frames in three collide, at step i % 6
                step[i % 6] = 1.0 + i % 5
            steps.append(step)
            w.write_frame(10**9 + i * 5 * 10**8, {
                bag.PLAN_TOKEN_TOPIC: rng.normal(size=(1, d)).astype(np.float32),
                bag.MOTION_TOKENS_TOPIC: rng.normal(size=(2 * n_modes, d)).astype(np.float32),
                bag.COLLISION_LOSS_TOPIC: np.array([[step.sum()]], np.float32),
                bag.COLLISION_LOSS_STEPS_TOPIC: step[None]})
    torch.manual_seed(0)
    cfg = ModelConfig(d=d, n_modes=n_modes, n_members=2, n_heads=4, ffn_dim=32, hidden_dim=16,
                      horizon_steps=(2, 4, 6))
    save_checkpoint(tmp_path / 'h.safetensors', build_model(cfg), 0.5, {'purpose': 'test'})
    out = tmp_path / 'eval.json'
    assert main(['eval', str(tmp_path / 'h.safetensors'), str(tmp_path / 'steps'),
                 '--json', str(out), '--quiet']) == 0
    rows = json.loads(out.read_text())['horizons']
    steps = np.stack(steps)
    assert [r['seconds'] for r in rows] == [1.0, 2.0, 3.0]
    assert [r['positives'] for r in rows] == [int((steps[:, :k].sum(1) > 0).sum())
                                              for k in (2, 4, 6)]
    assert all(r['frames'] == 40 and 0.0 <= r['auroc'] <= 1.0 for r in rows)
    assert 'collision within 1 s' in capsys.readouterr().out


SAMPLE_TRAIN, SAMPLE_TEST = SOURCE_BAGS / 'sample_train', SOURCE_BAGS / 'sample_test'
SAMPLE_TEST_FRAMES = bag.read_info(SAMPLE_TEST).message_counts[bag.PLAN_TOKEN_TOPIC]


@pytest.fixture(scope='module')
def fused(tmp_path_factory):
    """Return (a checkpoint with a fused monitor, trained on the sample bags; train's output)."""
    ckpt = tmp_path_factory.mktemp('fused') / 'fused.safetensors'
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        assert main(['train', str(SAMPLE_TRAIN), '--out', str(ckpt), '--epochs', '2',
                     '--ensemble', '2', '--fuse-geometry', '--quiet']) == 0
    return ckpt, printed.getvalue()


@pytest.fixture(scope='module')
def bare(tmp_path_factory):
    """Return the sample test bag without its geometry topics (the tokens and labels only)."""
    path = tmp_path_factory.mktemp('bare') / 'bare'
    with bag.BagWriter(path, custom_data=bag.read_info(SAMPLE_TEST).custom_data) as w:
        for frame in bag.iter_frames(SAMPLE_TEST, bag.TOKEN_TOPICS):
            w.write_frame(frame.stamp_ns, frame.tensors)
    return path


def test_fused_training_and_evaluation_on_the_sample_bags(fused, bare, tmp_path, capsys):
    # train --fuse-geometry fits the fused monitor on its validation frames; eval scores it
    # from the bags' geometry topics, beside the tokens' own metrics.
    from riskmonitor_ros import fusion as fusion_mod

    ckpt, printed = fused
    assert 'fused with geometry: threshold' in printed
    record = read_checkpoint_info(ckpt)
    assert record.fusion.features == fusion_mod.FEATURES
    out, predictions = tmp_path / 'eval.json', tmp_path / 'p.csv'
    assert main(['eval', str(ckpt), str(SAMPLE_TEST), '--json', str(out), '--predictions',
                 str(predictions), '--quiet']) == 0
    report = json.loads(out.read_text())
    assert 0.5 < report['fused']['auroc'] <= 1.0
    assert report['fused']['threshold'] == pytest.approx(record.fusion.threshold)
    header = predictions.read_text().splitlines()[0]
    assert header == 'bag,stamp_ns,label,risk,fused_risk'
    # A bag without the geometry topics cannot be scored fused: one clear error.
    capsys.readouterr()
    assert main(['eval', str(ckpt), str(bare), '--quiet']) == 1
    assert 'has no planner outputs' in capsys.readouterr().err


def _score_rows(argv, out):
    assert main(['score', *map(str, argv), '--out', str(out), '--precision', 'fp32',
                 '--no-plots', '--quiet']) == 0
    with open(out / 'frames.csv', newline='') as f:
        return list(csv.DictReader(f)), json.loads((out / 'summary.json').read_text())


def test_score_applies_the_fused_monitor_as_eval_and_the_node(fused, tmp_path, capsys):
    # score's risk is the fused one, eval's to 1.5e-6 (the CSV's 6 decimals, 5e-7, and the
    # folded model's rounding against eval's unfolded one, 1e-6); the brake policy runs on it at
    # the fusion's threshold.
    ckpt, _ = fused
    model, record = load_checkpoint(ckpt)
    data = dataset.load_dataset([SAMPLE_TEST], d=model.cfg.d, n_modes=model.cfg.n_modes)
    _, token_risk = recipe.evaluate(model, record.threshold, data)
    _, expected = recipe.evaluate_fusion(record.fusion, token_risk, data)
    threshold = record.fusion.threshold
    brakes = bag_scoring.brake_decisions(expected, data.stamp_ns, BrakeSettings(
        threshold=record.threshold), np.full(expected.size, threshold))
    for workers in ('1', '2'):
        rows, summary = _score_rows([ckpt, SAMPLE_TEST, '--workers', workers],
                                    tmp_path / workers)
        assert [int(r['stamp_ns']) for r in rows] == data.stamp_ns.tolist()
        np.testing.assert_allclose([float(r['risk']) for r in rows], expected, atol=1.5e-6,
                                   rtol=0)
        np.testing.assert_allclose([float(r['token_risk']) for r in rows], token_risk,
                                   atol=1.5e-6, rtol=0)
        assert {r['inputs'] for r in rows} == {'tokens+geometry'}
        assert [r['brake'] == '1' for r in rows] == brakes.tolist()
        assert summary['all']['inputs'] == {'tokens+geometry': SAMPLE_TEST_FRAMES, 'tokens': 0}
        assert summary['geometry'] == {'inputs': 'auto', 'fused_threshold': threshold}
    assert brakes.any() and not brakes.all()
    assert (f'inputs (auto): {SAMPLE_TEST_FRAMES} frames tokens+geometry, 0 tokens alone'
            in capsys.readouterr().out)
    # --geometry off: the tokens alone, as a checkpoint without a fused monitor.
    off, summary = _score_rows([ckpt, SAMPLE_TEST, '--geometry', 'off'], tmp_path / 'off')
    assert 'token_risk' not in off[0] and 'inputs' not in off[0] and 'geometry' not in summary
    assert [r['risk'] for r in off] == [r['token_risk'] for r in rows]


def test_score_geometry_required_and_a_bag_without_geometry(fused, bare, tmp_path, capsys):
    ckpt, _ = fused
    err = _error(capsys, ['score', str(ckpt), str(SAMPLE_TEST), str(bare), '--geometry',
                          'required', '--out', str(tmp_path / 'r'), '--quiet'])
    assert err.startswith('riskmonitor score: error:') and 'bare' in err
    assert '/planner/plan_waypoints' in err and 'required' in err
    tokens_only = tmp_path / 'tokens_only.safetensors'  # the sample bags' width, no fusion
    torch.manual_seed(0)
    save_checkpoint(tokens_only, build_model(ModelConfig(d=256, n_modes=6, n_members=1, n_heads=4,
                                                         ffn_dim=32, hidden_dim=16)), 0.5)
    err = _error(capsys, ['score', str(tokens_only), str(SAMPLE_TEST), '--geometry',
                          'required', '--out', str(tmp_path / 'r'), '--quiet'])
    assert 'no fused monitor' in err
    # auto: a bag without geometry is scored by the tokens alone, and says so.
    rows, summary = _score_rows([ckpt, bare], tmp_path / 'auto')
    assert {r['inputs'] for r in rows} == {'tokens'}
    assert [r['risk'] for r in rows] == [r['token_risk'] for r in rows]
    assert summary['all']['inputs'] == {'tokens+geometry': 0, 'tokens': SAMPLE_TEST_FRAMES}
