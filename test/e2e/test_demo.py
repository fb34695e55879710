"""The one-command demo end to end: node process, replay over Fast DDS, report, plots."""
import csv
import json
from pathlib import Path
import subprocess
import sys

import numpy as np
import pytest
from ros_harness import next_domain_id, ros_env

from riskmonitor_ros import bag, resources
from riskmonitor_ros.bag_scoring import brake_decisions
from riskmonitor_ros.brake import with_threshold
from riskmonitor_ros.checkpoint import load_checkpoint, save_checkpoint
from riskmonitor_ros.frame_scorer import RiskScorer
from riskmonitor_ros.thresholds import checkpoint_threshold

# docs/design.md (`demo`): the node's risks equal offline scoring's within 1e-6 in fp32 and
# 2e-3 in bf16. Measured on the sample bags: 7.2e-7 (fp32) and 1.8e-7 (bf16 emulated).
AGREEMENT = {'fp32': 1e-6, 'bf16': 2e-3}


def _rescore(rows, precision, checkpoint):
    """Score every frame of the bags in rows by its tokens as the node does: RiskScorer, one
    frame a call.

    Return {bag: (stamps (F,), risks (F,), member risks (F, E))} in each bag's frame order, and
    the checkpoint's brake settings.
    """
    scorer = RiskScorer(checkpoint, precision=precision)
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


def _run_demo(tmp_path, checkpoint=None, env=None):
    """Run `riskmonitor demo` on the bundled test bag; return (report, frames.csv rows, stdout).

    At --rate 20 (40 frames/s within a run; the 10 s between runs take half of the bag's
    time): the demo's queues are 200 deep and it waits for every status, so a loaded machine
    delays frames rather than losing them. The bundled test bag alone (465 of the 1,360 frames
    `make demo` plays): the rest is the same code for a minute more.
    """
    domain = next_domain_id()
    result = subprocess.run(
        [sys.executable, '-m', 'riskmonitor_ros.cli.main', 'demo', '--out', str(tmp_path),
         '--bags', str(resources.SOURCE_BAGS / 'sample_test'), '--rate', '20',
         '--domain-id', str(domain), '--quiet',
         *(['--checkpoint', str(checkpoint)] if checkpoint else [])],
        env=(env or (lambda e: e))(ros_env(domain)), capture_output=True, text=True,
        timeout=300)
    assert result.returncode == 0, result.stdout + result.stderr
    report = json.loads((tmp_path / 'report.json').read_text())
    assert report['frames_missing'] == 0
    assert report['frames_scored_by_node'] == report['frames_played'] > 100
    tolerance = AGREEMENT[report['precision']]
    assert report['risk_tolerance'] == tolerance  # the demo holds the node to the docs' claim
    assert report['max_abs_diff_node_vs_offline'] <= tolerance
    assert report['brake_mismatches'] == 0
    assert report['node_counters']['rejected'] == '0'
    with open(tmp_path / 'frames.csv', newline='') as f:
        rows = list(csv.DictReader(f))
    return report, rows, result.stdout


def _check_token_risks(rows, report, checkpoint, risk_column):
    """The node's token risks and member risks (frames.csv) against the bags' frames scored
    here, one frame a call as the node does; return the checkpoint's brake settings."""
    tolerance = AGREEMENT[report['precision']]
    scored, settings = _rescore(rows, report['precision'], checkpoint)
    for path, (stamps, risks, members) in scored.items():
        node = {int(r['stamp_ns']): r for r in rows if r['bag'] == path}
        assert sorted(node) == sorted(stamps.tolist()), path  # every frame, once
        node_risks = np.array([float(node[s][risk_column]) for s in stamps])
        node_members = np.array([[float(node[s][f'member_{i}_risk'])
                                  for i in range(members.shape[1])] for s in stamps])
        assert np.abs(node_risks - risks).max() <= tolerance, path
        assert np.abs(node_members - members).max() <= tolerance, path
    return scored, settings


def test_demo_on_the_bundled_bags_and_checkpoint(tmp_path, without_sim_extra):
    # As `make demo` on a fresh clone: the 'sim' extra (highway-env, scipy) is not installed.
    # The bundled checkpoint has a fused monitor and the sample bags carry the planner's
    # geometry: the node publishes the fused risk (the demo holds it and the brakes to offline
    # scoring's, score --geometry auto), with the token risk beneath it.
    checkpoint = resources.default_checkpoint()
    report, rows, stdout = _run_demo(tmp_path, env=without_sim_extra)
    inputs = report['inputs']
    assert inputs['tokens+geometry'] == report['frames_played'] and inputs['tokens'] == 0
    assert inputs['mismatches'] == 0
    assert {r['inputs'] for r in rows} == {'tokens+geometry'}
    assert any(r['risk'] != r['token_risk'] for r in rows)  # the node's fused risk
    _check_token_risks(rows, report, checkpoint, 'token_risk')
    assert report['summary']['metrics']['auroc'] > 0.6  # the bundled checkpoint beats chance
    for plot in report['plots']:
        with open(plot, 'rb') as f:
            assert f.read(8) == b'\x89PNG\r\n\x1a\n'
    assert 'AUROC' in stdout and 'node latency' in stdout
    assert f'{report["frames_played"]} frames tokens+geometry' in stdout
    # The bundled checkpoint's time-to-collision horizons, as the node published them: the
    # tokens' cumulative risks, under the token risk of the whole plan.
    horizons = report['horizons']
    assert [h['seconds'] for h in horizons] == [1.0, 2.0, 3.0]
    positives = [h['positives'] for h in horizons]
    assert positives == sorted(positives) and positives[0] > 0
    tolerance = AGREEMENT[report['precision']]
    assert all(h['max_abs_diff_node_vs_offline'] <= tolerance for h in horizons)
    assert all(h['auroc'] > 0.5 for h in horizons)
    for h in (1, 2, 3):
        assert f'collision within {h} s' in stdout
        assert all(0.0 <= float(r[f'risk_within_{h}s']) <= float(r['token_risk']) + 1e-6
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


def _token_checkpoint(path):
    """Write the bundled checkpoint without its fused monitor."""
    model, record = load_checkpoint(resources.default_checkpoint())
    info = {k: v for k, v in record.info.items() if k != 'fusion'}
    save_checkpoint(path, model, record.threshold, info, weights_dtype='bfloat16',
                    shift=record.shift)
    return path


@pytest.mark.slow  # a second demo run, minutes on a 2-core machine: `make test-all`
def test_demo_with_a_token_only_checkpoint_scores_and_brakes_on_the_tokens(tmp_path):
    # The geometry topics are played but a checkpoint without a fused monitor ignores them:
    # the node's risk is the tokens', and its brakes are the brake policy on those risks.
    ckpt = _token_checkpoint(tmp_path / 'tokens.safetensors')
    report, rows, _ = _run_demo(tmp_path, checkpoint=ckpt)
    scored, settings = _check_token_risks(rows, report, ckpt, 'risk')
    for path, (stamps, risks, _) in scored.items():
        node = {int(r['stamp_ns']): r for r in rows if r['bag'] == path}
        np.testing.assert_array_equal([node[s]['brake'] == '1' for s in stamps],
                                      brake_decisions(risks, stamps, settings), path)
