"""riskmonitor score against the model called directly, the brake policy and the metrics."""
import csv
import json
import platform

import numpy as np
from PIL import Image
import pytest
import torch

from riskmonitor_ros import (bag, bag_scoring, brake, metrics, scoring_workers,
                             synthetic)
from riskmonitor_ros.checkpoint import load_checkpoint, save_checkpoint
from riskmonitor_ros.allocator import keep_freed_memory
from riskmonitor_ros.cli.main import main
from riskmonitor_ros.model import build_model, ModelConfig, predict_risk

D = 32


@pytest.fixture(scope='module')
def files(tmp_path_factory):
    root = tmp_path_factory.mktemp('score')
    spec = synthetic.SyntheticSpec(d=D, sequences=8, frames_per_sequence=12, seed=2)
    synthetic.write_bag(root / 'drives', spec)
    with bag.BagWriter(root / 'unlabelled', custom_data={bag.META_N_MODES: '6'}) as writer:
        for stamp, tensors in synthetic.generate_frames(spec):
            del tensors[bag.COLLISION_LOSS_TOPIC]
            writer.write_frame(stamp, tensors)
    torch.manual_seed(0)
    cfg = ModelConfig(d=D, n_modes=6, n_members=3, n_heads=4, ffn_dim=32, hidden_dim=16)
    save_checkpoint(root / 'rm.safetensors', build_model(cfg), 0.5)
    return root


def _rows(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def _direct(ckpt, bag_path):
    """Return (stamps, risks, member risks (E, F), labels) with the model called frame by frame."""
    model, _ = load_checkpoint(ckpt)
    stamps, risks, members, labels = [], [], [], []
    for frame in bag.iter_frames(bag_path, topics=bag.TOKEN_TOPICS[:2]):
        plan = torch.from_numpy(frame.tensors[bag.PLAN_TOKEN_TOPIC].copy())  # (1, d)
        motion = torch.from_numpy(frame.tensors[bag.MOTION_TOKENS_TOPIC].reshape(
            1, -1, 6, D).copy())
        risk, member = predict_risk(model, plan, motion, torch.ones(motion.shape[:2], dtype=bool))
        stamps.append(frame.stamp_ns)
        risks.append(float(risk[0]))
        members.append(member[:, 0].numpy())
    for frame in bag.iter_frames(bag_path, topics=bag.TOKEN_TOPICS[2:]):
        labels.append(frame.tensors[bag.COLLISION_LOSS_TOPIC][0, 0] > 0)
    return np.array(stamps), np.array(risks), np.array(members).T, np.array(labels, bool)


def _brake_per_sequence(risks, stamps, settings):
    """The node's policy, restarted where the stamps jump by more than 1 s."""
    cuts = np.flatnonzero(np.diff(stamps) > 1e9) + 1
    return np.concatenate([brake.brake_series(r, s * 1e-9, settings)
                           for r, s in zip(np.split(risks, cuts), np.split(stamps, cuts))])


def _is_png(path):
    assert path.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n', path
    assert path.stat().st_size > 10_000, path
    with Image.open(path) as image:
        assert image.width >= 500 and image.height >= 400, (path, image.size)


def test_score_matches_the_model_brake_policy_and_metrics(files, tmp_path, capsys):
    out = tmp_path / 'out'
    argv = ['score', str(files / 'rm.safetensors'), str(files / 'drives'), '--out', str(out),
            '--precision', 'fp32', '--threshold', '0.45', '--engage-frames', '2',
            '--min-hold-s', '0.3', '--bag-out', '--quiet']
    assert main(argv) == 0
    printed = capsys.readouterr().out
    stamps, risks, members, labels = _direct(files / 'rm.safetensors', files / 'drives')
    rows = _rows(out / 'frames.csv')
    assert [int(r['stamp_ns']) for r in rows] == stamps.tolist()
    assert [float(r['risk']) for r in rows] == pytest.approx(risks.tolist(), abs=1e-6)
    for i in range(3):
        assert [float(r[f'member_{i}_risk']) for r in rows] == pytest.approx(
            members[i].tolist(), abs=1e-6)
    assert [r['label'] for r in rows] == [str(int(x)) for x in labels]
    settings = brake.BrakeSettings(threshold=0.45, hysteresis=0.1, engage_frames=2,
                                   min_hold_s=0.3)
    expected_brake = _brake_per_sequence(np.array([float(r['risk']) for r in rows]), stamps,
                                         settings)
    assert [r['brake'] == '1' for r in rows] == expected_brake.tolist()
    assert expected_brake.any() and not expected_brake.all()

    summary = json.loads((out / 'summary.json').read_text())
    stats = summary['all']
    assert stats['frames'] == len(rows) == 96 and stats['sequences'] == 8
    assert stats['alarms'] == int(expected_brake.sum())
    onsets = expected_brake & ~np.r_[False, expected_brake[:-1]]
    onsets[np.flatnonzero(np.diff(stamps) > 1e9) + 1] = expected_brake[
        np.flatnonzero(np.diff(stamps) > 1e9) + 1]
    assert stats['brake_events'] == int(onsets.sum())
    report = metrics.classification_report(labels, risks)
    assert stats['metrics'].keys() == report.keys()
    for key, value in report.items():
        assert stats['metrics'][key] == pytest.approx(value, abs=1e-5), key
    assert summary['brake']['threshold'] == 0.45 and summary['precision'] == 'fp32'
    assert 'drives' in printed and 'AUROC' in printed

    for name in ('risk_drives.png', 'pr.png', 'roc.png', 'reliability.png'):
        _is_png(out / name)
    messages = list(bag.iter_messages(out / 'drives_scores'))
    risk_msgs = [m for m in messages if m[0] == '/riskmonitor/risk']
    brake_msgs = [m for m in messages if m[0] == '/riskmonitor/brake']
    assert [m[1] for m in risk_msgs[:1] + brake_msgs[:1]] == ['std_msgs/msg/Float32',
                                                              'std_msgs/msg/Bool']
    assert [m[2] for m in risk_msgs] == [m[2] for m in brake_msgs] == stamps.tolist()
    assert [m[3].data for m in risk_msgs] == pytest.approx(risks.tolist(), abs=1e-6)
    assert [m[3].data for m in brake_msgs] == expected_brake.tolist()


def test_default_brake_settings_are_the_nodes(files, tmp_path):
    out = tmp_path / 'out'
    assert main(['score', str(files / 'rm.safetensors'), str(files / 'drives'), '--out',
                 str(out), '--precision', 'fp32', '--no-plots', '--quiet']) == 0
    summary = json.loads((out / 'summary.json').read_text())
    defaults = brake.BrakeSettings()
    assert summary['brake'] == {'threshold': 0.5, 'hysteresis': defaults.hysteresis,
                                'engage_frames': defaults.engage_frames,
                                'min_hold_s': defaults.min_hold_s,
                                'threshold_from': 'max_f1',  # the node's threshold_mode
                                'sequence_gap_s': 1.0}
    assert summary['plots'] == [] and not list(out.glob('*.png'))


def test_bf16_stays_close_to_fp32(files, tmp_path):
    assert main(['score', str(files / 'rm.safetensors'), str(files / 'drives'), '--out',
                 str(tmp_path), '--precision', 'bf16', '--no-plots', '--quiet']) == 0
    _, risks, members, _ = _direct(files / 'rm.safetensors', files / 'drives')
    rows = _rows(tmp_path / 'frames.csv')
    got = np.array([float(r['risk']) for r in rows])
    got_members = np.array([[float(r[f'member_{i}_risk']) for r in rows] for i in range(3)])
    # docs/design.md: bf16 risks within 1e-3 of fp32, a member's within 3e-3. Measured on this
    # bag 4.2e-4 and 8.9e-4: asserted with margins of 1.4 and 1.7.
    assert np.abs(got - risks).max() <= 6e-4
    assert np.abs(got_members - members).max() <= 1.5e-3
    assert np.abs(got - risks).max() > 1e-6  # bf16 arithmetic, not fp32's


def test_onnxruntime_backend_scores_as_torch(files, tmp_path, capsys):
    # In 2 forked worker processes; --workers 1 runs the same bag_scoring.score_bag in the
    # parent, which the other tests of this file cover.
    from riskmonitor_ros import onnx_model
    export = tmp_path / 'rm.onnx'
    onnx_model.export(files / 'rm.safetensors', export)
    runs = {'torch': [str(files / 'rm.safetensors'), '--precision', 'fp32'],
            'onnx': [str(export), '--backend', 'onnxruntime'],
            'exported_now': [str(files / 'rm.safetensors'), '--backend', 'onnxruntime']}
    rows = {}
    for name, head in runs.items():
        assert main(['score', *head, str(files / 'drives'), str(files / 'unlabelled'),
                     '--out', str(tmp_path / name), '--workers', '2', '--no-plots',
                     '--quiet']) == 0
        rows[name] = _rows(tmp_path / name / 'frames.csv')
        summary = json.loads((tmp_path / name / 'summary.json').read_text())
        assert summary['backend'] == ('torch' if name == 'torch' else 'onnxruntime')
    for name in ('onnx', 'exported_now'):
        assert len(rows[name]) == len(rows['torch']) > 0
        for a, b in zip(rows['torch'], rows[name]):
            assert (a['bag'], a['stamp_ns'], a['brake']) == (b['bag'], b['stamp_ns'], b['brake'])
            for key in ('risk', 'member_0_risk', 'member_2_risk'):
                assert float(a[key]) == pytest.approx(float(b[key]), abs=2e-6)
    capsys.readouterr()
    # An export under torch, and a precision of the other backend, are one line each.
    assert main(['score', str(export), str(files / 'drives'), '--out', str(tmp_path / 'x'),
                 '--quiet']) == 1
    assert main(['score', str(export), str(files / 'drives'), '--out', str(tmp_path / 'y'),
                 '--backend', 'onnxruntime', '--precision', 'bf16', '--quiet']) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and 'runs under --backend onnxruntime' in err[0]
    assert 'bf16 runs under --backend torch' in err[1]


def test_unlabelled_bag_scores_without_metrics(files, tmp_path, capsys):
    assert main(['score', str(files / 'rm.safetensors'), str(files / 'unlabelled'),
                 str(files / 'drives'), '--out', str(tmp_path), '--precision', 'fp32',
                 '--quiet']) == 0
    rows = _rows(tmp_path / 'frames.csv')
    unlabelled = [r for r in rows if r['bag'].endswith('unlabelled')]
    assert len(unlabelled) == 96 and {r['label'] for r in unlabelled} == {''}
    summary = json.loads((tmp_path / 'summary.json').read_text())
    assert 'metrics' not in summary['bags'][0] and 'metrics' in summary['bags'][1]
    assert summary['all']['labelled_frames'] == 96 and summary['all']['frames'] == 192
    _is_png(tmp_path / 'risk_unlabelled.png')
    assert main(['score', str(files / 'rm.safetensors'), str(files / 'unlabelled'), '--out',
                 str(tmp_path / 'only'), '--quiet']) == 0
    assert sorted(p.name for p in (tmp_path / 'only').glob('*.png')) == ['risk_unlabelled.png']
    assert 'AUROC' in capsys.readouterr().out  # the column, with '-' in it


def test_bad_input_is_one_line_naming_the_file(files, tmp_path, capsys):
    garbage = tmp_path / 'garbage.mcap'
    garbage.write_bytes(b'not an mcap file at all' * 100)
    ckpt = str(files / 'rm.safetensors')
    cases = [
        (['score', ckpt, str(garbage)], 'garbage.mcap'),
        (['score', str(garbage), str(files / 'drives')], 'garbage.mcap'),
        (['score', ckpt, str(files / 'drives'), '--hysteresis', '1.0'], 'hysteresis'),
    ]
    for argv, name in cases:
        assert main(argv + ['--out', str(tmp_path / 'o'), '--quiet']) == 1
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and name in err[0] and err[0].startswith('riskmonitor score:'), err
    d16 = tmp_path / 'd16'
    synthetic.write_bag(d16, synthetic.SyntheticSpec(d=16, sequences=1, frames_per_sequence=2))
    assert main(['score', ckpt, str(d16), '--out', str(tmp_path / 'o'), '--quiet']) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and 'd16' in err[0], err


def test_batches_are_the_frames_zero_padded(tmp_path):
    rng = np.random.default_rng(3)
    agents = [2, 0, 5, 1, 1, 0, 3, 7, 2, 2, 0, 4, 6, 1]  # capacity grows; batches compact
    path = tmp_path / 'agents'
    with bag.BagWriter(path, custom_data={bag.META_N_MODES: '6'}) as writer:
        for i, n in enumerate(agents):
            writer.write_frame(10**18 + i * 10**8, {
                bag.PLAN_TOKEN_TOPIC: rng.standard_normal((1, D)).astype(np.float32),
                bag.MOTION_TOKENS_TOPIC: rng.standard_normal((n * 6, D)).astype(np.float32)})
    frames = list(bag.iter_frames(path, topics=bag.TOKEN_TOPICS[:2]))
    for batch_size in (1, 3, 4, 64):
        start = 0
        for batch in bag_scoring.read_batches(path, D, 6, batch_size):
            chunk = frames[start:start + batch_size]
            motions = [f.tensors[bag.MOTION_TOKENS_TOPIC].reshape(-1, 6, D) for f in chunk]
            expected = np.zeros((len(chunk), max(len(m) for m in motions), 6, D), np.float32)
            for row, motion in zip(expected, motions):
                row[:len(motion)] = motion
            np.testing.assert_array_equal(batch.motion_tokens.numpy(), expected)
            assert batch.motion_tokens.is_contiguous()
            np.testing.assert_array_equal(batch.n_agents, [len(m) for m in motions])
            np.testing.assert_array_equal(batch.plan_token, np.concatenate(
                [f.tensors[bag.PLAN_TOKEN_TOPIC] for f in chunk]))
            start += len(chunk)
        assert start == len(frames)


def test_freed_memory_is_kept_with_glibc():
    assert keep_freed_memory() == (platform.libc_ver()[0] == 'glibc')


class _Progress:
    def __init__(self):
        self.n = 0

    def update(self, n):
        self.n += n


def test_worker_processes_give_the_one_process_results_in_bag_order(files, tmp_path):
    model, record = load_checkpoint(files / 'rm.safetensors')
    settings = brake.BrakeSettings(threshold=0.45)
    paths = [files / 'unlabelled', files / 'drives', files / 'unlabelled']
    one = scoring_workers.score_bags(model, paths, settings, 16, 'fp32', workers=1)
    progress = _Progress()
    two = scoring_workers.score_bags(model, paths, settings, 16, 'fp32', progress=progress,
                                     workers=2)
    assert [r.path for r in two] == paths
    for a, b in zip(one, two):
        for field in ('stamp_ns', 'sequence', 'n_agents', 'risk', 'member_risk', 'brake'):
            np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
        np.testing.assert_array_equal(a.collision_loss, b.collision_loss)  # NaN where unlabelled
        assert a.report.frames == b.report.frames == a.risk.size
    assert progress.n == sum(r.risk.size for r in one)


@pytest.mark.parametrize('workers', ['1', '2'])
def test_a_bad_bag_is_one_line_naming_it_and_the_others_finish(files, tmp_path, capsys,
                                                               workers):
    garbage = tmp_path / 'garbage.mcap'
    garbage.write_bytes(b'not an mcap file at all' * 100)
    d16 = tmp_path / 'd16'  # readable, but its tokens do not fit the checkpoint (in a worker)
    synthetic.write_bag(d16, synthetic.SyntheticSpec(d=16, sequences=1, frames_per_sequence=2))
    out = tmp_path / 'o'
    assert main(['score', str(files / 'rm.safetensors'), str(garbage), str(files / 'drives'),
                 str(d16), '--out', str(out), '--workers', workers, '--no-plots',
                 '--quiet']) == 1
    captured = capsys.readouterr()
    err = captured.err.strip().splitlines()
    assert len(err) == 2 and 'garbage.mcap' in err[0] and 'd16' in err[1], err
    assert '2 of 3 bag(s) failed' in captured.out
    assert len(_rows(out / 'frames.csv')) == 96  # the good bag's frames, all of them
    summary = json.loads((out / 'summary.json').read_text())
    assert [f['bag'] for f in summary['failed']] == [str(garbage), str(d16)]
    assert summary['all']['frames'] == 96


def test_score_gives_each_frame_its_shift_score(tmp_path):
    # The bundled checkpoint carries shift statistics: each frame's score in frames.csv is the
    # node's (RiskScorer.shift_score on that frame's tokens), in one process and in workers.
    from riskmonitor_ros.frame_scorer import RiskScorer
    from riskmonitor_ros.resources import DEFAULT_CHECKPOINT, SOURCE_BAGS

    path = SOURCE_BAGS / 'sample_test'
    scorer = RiskScorer(DEFAULT_CHECKPOINT)
    expected = [scorer.shift_score(f.tensors[bag.PLAN_TOKEN_TOPIC][0],
                                   f.tensors[bag.MOTION_TOKENS_TOPIC].reshape(
                                       -1, scorer.n_modes, scorer.d))
                for f in bag.iter_frames(path)]
    threshold = scorer.record.shift.threshold
    for workers in ('1', '2'):
        out = tmp_path / workers
        assert main(['score', str(DEFAULT_CHECKPOINT), str(path), '--out', str(out),
                     '--precision', 'fp32', '--workers', workers, '--no-plots',
                     '--quiet']) == 0
        rows = _rows(out / 'frames.csv')
        assert [float(r['shift_score']) for r in rows] == pytest.approx(expected, rel=1e-4)
        assert [r['shifted'] for r in rows] == [str(int(x > threshold)) for x in expected]


def test_score_writes_each_horizons_risk(files, tmp_path):
    # A checkpoint with 1, 2 and 3 s horizons: frames.csv carries P(collision within each), as
    # the node computes them (RiskScorer.score_all), in one process and in workers.
    from riskmonitor_ros.frame_scorer import RiskScorer

    torch.manual_seed(1)
    cfg = ModelConfig(d=D, n_modes=6, n_members=3, n_heads=4, ffn_dim=32, hidden_dim=16,
                      horizon_steps=(2, 4, 6))
    ckpt = tmp_path / 'horizons.safetensors'
    save_checkpoint(ckpt, build_model(cfg), 0.5)
    scorer = RiskScorer(ckpt, precision='fp32')
    expected = np.array([scorer.score_all(f.tensors[bag.PLAN_TOKEN_TOPIC][0],
                                          f.tensors[bag.MOTION_TOKENS_TOPIC].reshape(-1, 6, D))[2]
                         for f in bag.iter_frames(files / 'drives')])
    for workers in ('1', '2'):
        out = tmp_path / workers
        assert main(['score', str(ckpt), str(files / 'drives'), '--out', str(out),
                     '--precision', 'fp32', '--workers', workers, '--no-plots',
                     '--quiet']) == 0
        rows = _rows(out / 'frames.csv')
        got = np.array([[float(r[f'risk_within_{h}s']) for h in (1, 2, 3)] for r in rows])
        assert got == pytest.approx(expected, abs=1e-5)
        assert [float(r['risk']) for r in rows] == pytest.approx(got[:, 2], abs=1e-5)


def test_bag_out_with_the_scene_draws_each_frames_geometry(tmp_path, capsys):
    # The sample bags carry the planner's geometry: each scored frame gets a MarkerArray of its
    # plan and agents at its stamp, readable by another rosbag2 reader.
    from rosbags.highlevel import AnyReader

    from riskmonitor_ros.resources import DEFAULT_CHECKPOINT, SOURCE_BAGS

    path, out = SOURCE_BAGS / 'sample_test', tmp_path / 'o'
    assert main(['score', str(DEFAULT_CHECKPOINT), str(path), '--out', str(out), '--bag-out',
                 '--scene', '--no-plots', '--quiet']) == 0
    geometry = {f.stamp_ns: f.tensors for f in bag.iter_frames(path, bag.PREDICTION_TOPICS)}
    rows = _rows(out / 'frames.csv')
    with AnyReader([out / 'sample_test_scores']) as reader:
        (connection,) = [c for c in reader.connections if c.topic == '/riskmonitor/scene']
        assert connection.msgtype == 'visualization_msgs/msg/MarkerArray'
        scenes = [(t, reader.deserialize(raw, connection.msgtype))
                  for _, t, raw in reader.messages(connections=[connection])]
    assert [t for t, _ in scenes] == [int(r['stamp_ns']) for r in rows]
    for (stamp, msg), row in zip(scenes, rows):
        cubes = [m for m in msg.markers if m.type == 1]
        boxes = geometry[stamp][bag.AGENT_BOXES_TOPIC]
        assert len(cubes) == 1 + len(boxes)  # the ego and every perceived agent
        for cube, box in zip(cubes[1:], boxes):
            assert (cube.pose.position.x, cube.pose.position.y) == pytest.approx(
                tuple(box[:2]), abs=1e-5)
        plan = [m for m in msg.markers if m.type == 4][0]
        assert plan.points[-1].x == pytest.approx(
            geometry[stamp][bag.PLAN_WAYPOINTS_TOPIC][-1, 0], abs=1e-5)
        assert (plan.color.r == 1.0) == (row['brake'] == '1')
    assert main(['score', str(DEFAULT_CHECKPOINT), str(path), '--out', str(out), '--scene',
                 '--quiet']) == 1
    assert 'pass both' in capsys.readouterr().err
