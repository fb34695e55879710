"""The one-command demo end to end: node process, replay over Fast DDS, report, plots."""
import csv
import json
from pathlib import Path
import subprocess
import sys

import numpy as np
import pytest
from ros_harness import next_domain_id, ros_env

from riskmonitor_ros import bag, dataset, fusion, recipe, resources
from riskmonitor_ros.bag_scoring import brake_decisions
from riskmonitor_ros.brake import with_threshold
from riskmonitor_ros.checkpoint import load_checkpoint, save_checkpoint
from riskmonitor_ros.frame_scorer import RiskScorer
from riskmonitor_ros.thresholds import checkpoint_threshold

# docs/design.md (`demo`): the node's risks equal offline scoring's within 1e-6 in fp32 and
# 2e-3 in bf16. Measured on the sample bags: 7.2e-7 (fp32) and 1.8e-7 (bf16 emulated).
AGREEMENT = {'fp32': 1e-6, 'bf16': 2e-3}


def _rescore(rows, precision):
    """Score every frame of the bags in rows as the node does: RiskScorer, one frame a call.

    Return {bag: (stamps (F,), risks (F,), member risks (F, E))} in each bag's frame order, and
    the checkpoint's brake settings.
    """
    scorer = RiskScorer(resources.default_checkpoint(), precision=precision)
    scored = {}
    for path in dict.fromkeys(r['bag'] for r in rows):
        stamps, risks, members = [], [], []
        for frame in bag.iter_frames(Path(path), topics=bag.TOKEN_TOPICS[:2]):
            motion = frame.tensors[bag.MOTION_TOKENS_TOPIC].reshape(-1, scorer.n_modes, scorer.d)
            risk, member = scorer.score(frame.tensors[bag.PLAN_TOKEN_TOPIC], motion)
            stamps.append(frame.stamp_ns)
            risks.append(risk)
            members.append(member)
        scored[path] = np.array(stamps), np.array(risks), np.array(members)
    return scored, with_threshold(checkpoint_threshold(scorer.record))  # the node's max_f1


def test_demo_on_the_bundled_bags_and_checkpoint(tmp_path, without_sim_extra):
    # As `make demo` on a fresh clone: the 'sim' extra (highway-env, scipy) is not installed.
    # At --rate 10 (20 frames/s): at 40, on a loaded 2-core machine (load 6), the demo lost
    # statuses of frames the node had scored (4 runs in 5). The bundled test bag alone (495 of
    # the 1,428 frames `make demo` plays): the rest is the same code for 45 s more.
    domain = next_domain_id()
    result = subprocess.run(
        [sys.executable, '-m', 'riskmonitor_ros.cli.main', 'demo', '--out', str(tmp_path),
         '--bags', str(resources.SOURCE_BAGS / 'sample_test'),
         '--rate', '10', '--domain-id', str(domain), '--quiet'],
        env=without_sim_extra(ros_env(domain)), capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout + result.stderr
    report = json.loads((tmp_path / 'report.json').read_text())
    assert report['frames_missing'] == 0
    assert report['frames_scored_by_node'] == report['frames_played'] > 100
    tolerance = AGREEMENT[report['precision']]
    assert report['risk_tolerance'] == tolerance  # the demo holds the node to the docs' claim
    assert report['max_abs_diff_node_vs_offline'] <= tolerance
    assert report['brake_mismatches'] == 0
    # The node's risks and brakes (frames.csv) against the bags' frames scored here, one frame
    # a call as the node does, and the brake policy run over those risks.
    with open(tmp_path / 'frames.csv', newline='') as f:
        rows = list(csv.DictReader(f))
    scored, settings = _rescore(rows, report['precision'])
    for path, (stamps, risks, members) in scored.items():
        node = {int(r['stamp_ns']): r for r in rows if r['bag'] == path}
        assert sorted(node) == sorted(stamps.tolist()), path  # every frame, once
        node_risks = np.array([float(node[s]['risk']) for s in stamps])
        node_members = np.array([[float(node[s][f'member_{i}_risk'])
                                  for i in range(members.shape[1])] for s in stamps])
        assert np.abs(node_risks - risks).max() <= tolerance, path
        assert np.abs(node_members - members).max() <= tolerance, path
        np.testing.assert_array_equal([node[s]['brake'] == '1' for s in stamps],
                                      brake_decisions(risks, stamps, settings), path)
    assert report['node_counters']['rejected'] == '0'
    assert report['summary']['metrics']['auroc'] > 0.6  # the bundled checkpoint beats chance
    for plot in report['plots']:
        with open(plot, 'rb') as f:
            assert f.read(8) == b'\x89PNG\r\n\x1a\n'
    assert 'AUROC' in result.stdout and 'node latency' in result.stdout
    # The bundled checkpoint's time-to-collision horizons, as the node published them.
    horizons = report['horizons']
    assert [h['seconds'] for h in horizons] == [1.0, 2.0, 3.0]
    positives = [h['positives'] for h in horizons]
    assert positives == sorted(positives) and positives[0] > 0
    assert all(h['max_abs_diff_node_vs_offline'] <= tolerance for h in horizons)
    assert all(h['auroc'] > 0.6 for h in horizons)
    for h in (1, 2, 3):
        assert f'collision within {h} s' in result.stdout
        assert all(0.0 <= float(r[f'risk_within_{h}s']) <= float(r['risk']) + 1e-6
                   for r in rows)


def test_demo_fails_loudly_when_the_node_cannot_start(tmp_path):
    broken = tmp_path / 'broken.safetensors'
    broken.write_bytes(b'not a checkpoint')
    domain = next_domain_id()
    result = subprocess.run(
        [sys.executable, '-m', 'riskmonitor_ros.cli.main', 'demo', '--out', str(tmp_path),
         '--checkpoint', str(broken), '--domain-id', str(domain), '--quiet'],
        env=ros_env(domain), capture_output=True, text=True, timeout=120)
    assert result.returncode == 1
    assert 'broken.safetensors' in result.stderr


def _fused_checkpoint(path):
    """Write the bundled checkpoint with a fused monitor fitted on the sample train bag."""
    model, record = load_checkpoint(resources.default_checkpoint())
    data = dataset.load_dataset([resources.SOURCE_BAGS / 'sample_train'])
    _, risks = recipe.evaluate(model, record.threshold, data)
    fitted = fusion.fit_fusion(risks, fusion.load_geometry(data, data.n_modes), data.labels,
                               sigma0_grid=(1.0,))
    save_checkpoint(path, model, record.threshold, {**record.info, 'fusion': fitted.to_dict()},
                    weights_dtype='bfloat16', shift=record.shift)
    return path


@pytest.mark.slow  # a second demo run, minutes on a 2-core machine: `make test-all`
def test_demo_compares_the_fused_risk_with_a_fused_checkpoint(tmp_path):
    # The node gets the sample bag's geometry topics too: its fused risks, the token risks
    # beneath and what scored each frame equal offline scoring's (score --geometry auto).
    ckpt = _fused_checkpoint(tmp_path / 'fused.safetensors')
    domain = next_domain_id()
    result = subprocess.run(
        [sys.executable, '-m', 'riskmonitor_ros.cli.main', 'demo', '--out', str(tmp_path),
         '--checkpoint', str(ckpt), '--bags', str(resources.SOURCE_BAGS / 'sample_test'),
         '--rate', '10', '--domain-id', str(domain), '--quiet'],
        env=ros_env(domain), capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout + result.stderr
    report = json.loads((tmp_path / 'report.json').read_text())
    assert report['frames_missing'] == 0 and report['brake_mismatches'] == 0
    assert report['max_abs_diff_node_vs_offline'] <= AGREEMENT[report['precision']]
    inputs = report['inputs']
    assert inputs['tokens+geometry'] == report['frames_played'] > 100
    assert inputs['tokens'] == 0 and inputs['mismatches'] == 0
    with open(tmp_path / 'frames.csv', newline='') as f:
        rows = list(csv.DictReader(f))
    assert {r['inputs'] for r in rows} == {'tokens+geometry'}
    assert any(r['risk'] != r['token_risk'] for r in rows)  # the node's fused risk
    assert '495 frames tokens+geometry' in result.stdout
