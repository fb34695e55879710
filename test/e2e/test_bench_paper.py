"""`riskmonitor bench paper --quick` end to end: every stage, the report and its schema."""
import json
import subprocess
import sys

import pytest
from ros_harness import next_domain_id, ros_env

pytestmark = pytest.mark.slow  # 6 min alone on a 2-core EPYC: `make test-all`

FUSED = 'RiskMonitor + geometry'
METHODS = {'RiskMonitor', 'LP-FCN', 'RBD', 'RBD (all modes)', 'GMM', 'MC Dropout', FUSED}
# Every closed-loop row brakes through the node's brake policy; the planner and U-opt are the
# bases, the monitor also brakes on top of U-opt.
POLICIES = {'planner', 'uopt', 'corridor', 'oracle', 'riskmonitor', 'lpfcn', 'rbd', 'gmm',
            'uopt+riskmonitor'}
MODE_POLICIES = {'riskmonitor[false_alarm]', 'riskmonitor[miss]'}
PER_FRAME = {f'{p}[per_frame]' for p in ('corridor', 'oracle', 'riskmonitor', 'lpfcn', 'rbd',
                                         'gmm')}
STAGES = ('data', 'open_loop', 'per_set', 'regression', 'actionable', 'horizons', 'ablations',
          'learning_curve', 'closed_loop')


def test_quick_paper_benchmark_end_to_end(tmp_path):
    domain = next_domain_id()
    out = tmp_path / 'paper'
    result = subprocess.run(
        [sys.executable, '-m', 'riskmonitor_ros.cli.main', 'bench', 'paper', '--quick',
         '--out', str(out), '--domain-id', str(domain), '--quiet'],
        env=ros_env(domain), capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    results = json.loads((out / 'results.json').read_text())
    # The schema: open_loop[SET][METHOD] metrics, closed_loop[TYPE][POLICY], false brakes.
    assert set(results['open_loop']) == {'nominal', 'critical'}
    for set_results in results['open_loop'].values():
        assert set(set_results) == METHODS
        for method, entry in set_results.items():
            for key in ('auroc', 'ap', 'pr30', 'pr50', 'pr70', 'pr100', 'pr30_interp'):
                assert 0.0 <= entry[key] <= 1.0, (method, key)
                low, high = entry['ci'][key]
                assert low <= high
            assert 'ece' in entry
    assert {'stationary', 'frontal', 'side', 'average'} <= set(results['closed_loop'])
    for by_policy in results['closed_loop'].values():
        # The four policies, and a RiskMonitor row per threshold mode its validation supports.
        assert POLICIES <= set(by_policy) <= POLICIES | MODE_POLICIES
        for entry in by_policy.values():
            assert 0.0 <= entry['collision_rate'] <= 1.0 and 0.0 <= entry['ncap_score'] <= 5.0
    assert POLICIES <= set(results['false_brake_rate']) <= POLICIES | MODE_POLICIES
    assert results['false_brake_rate']['planner'] == 0.0  # the planner alone never brakes
    for by_policy in results['closed_loop_per_frame'].values():
        assert set(by_policy) == PER_FRAME
    assert set(results['oracle_ceiling']) == {'stationary', 'frontal', 'side'}
    reduction = results['closed_loop_reductions']['riskmonitor']
    assert set(reduction) == {'vs_planner', 'vs_uopt', 'vs_corridor'}
    assert 'min_hold_s' in results['brake_settings']
    # Open loop per scenario type, and paired differences RiskMonitor minus each baseline.
    assert {'stationary', 'frontal', 'side'} <= set(results['open_loop_by_type']['critical'])
    for set_name in ('nominal', 'critical'):
        assert set(results['paired'][set_name]) == METHODS - {'RiskMonitor', FUSED}
        assert set(results['paired_fused'][set_name]) == METHODS - {FUSED}
        for entry in results['paired'][set_name].values():
            assert {'difference', 'interval', 'excludes_zero'} <= set(entry['auroc'])
        assert set(results['per_set'][set_name]) == {'RiskMonitor', 'LP-FCN',
                                                     'RiskMonitor (pooled, shipped)'}
        assert results['per_set'][set_name]['RiskMonitor']['focal_alpha'] == 0.5
        assert set(results['regression'][set_name]) == {'classification', 'regression',
                                                        'paired'}
    assert set(results['open_loop_extras']['fusion']['features']) == {
        'riskmonitor_logit', 'rbd_all_log1p', 'rbd_top_log1p', 'gmm_logit'}
    assert results['settings']['perception'] == 'ideal'
    points = results['learning_curve']['points']
    assert {p['method'] for p in points} == {'RiskMonitor', 'LP-FCN'}
    assert sorted({p['frames'] for p in points})[0] >= 150
    for name in STAGES:
        assert (out / 'stages' / f'{name}.json').exists(), name
    # The balanced critical test set meets the integer program's share.
    critical = results['data']['test_critical']
    assert 0.46 <= critical['balance']['collision_share'] <= 0.54
    assert critical['bag']['collision_frame_share'] == critical['balance']['collision_share']
    # RiskMonitor through ROS decides exactly as the in-process path.
    ros = results['ros_vs_inprocess']
    assert ros['frames'] > 0 and ros['brake_decisions_differ'] == 0
    assert set(results['ablations']) == {'ensemble_size', 'mixup_alpha', 'decoder_layers',
                                         'inputs'}
    # The actionable stage: calibration per set and method, every threshold mode, the shift.
    actionable = results['actionable']
    for set_name in ('nominal', 'critical'):
        assert set(actionable['calibration'][set_name]) == {'RiskMonitor', 'LP-FCN'}
        for row in actionable['calibration'][set_name].values():
            assert row['map'] in ('identity', 'temperature', 'platt', 'isotonic')
            for key in ('ece10_before', 'ece10_after', 'ece15_before', 'ece15_after'):
                assert 0.0 <= row[key] <= 1.0
    assert set(actionable['threshold_modes']) == {'max_f1', 'false_alarm', 'miss'}
    assert 0.0 <= actionable['threshold_modes']['max_f1']['threshold'] <= 1.0
    assert actionable['shift']['held_out_kind'] == 'side'
    assert actionable['shift']['held_out_frames'] > 0
    # The horizons: AUROC per horizon on both test sets, graded braking in closed loop.
    horizons = results['horizons']
    assert horizons['horizons_s'] == [1.0, 2.0, 3.0]
    for set_name in ('nominal', 'critical'):
        per_horizon = horizons['open_loop'][set_name]['horizons']
        assert [h['seconds'] for h in per_horizon] == [1.0, 2.0, 3.0]
        positives = [h['positives'] for h in per_horizon]
        assert positives == sorted(positives)  # within 1 s is within 2 s is within 3 s
    graded = {'planner', 'riskmonitor', 'riskmonitor@1s', 'riskmonitor@2s'}
    assert set(horizons['closed_loop']['average']) == graded
    assert set(horizons['false_brake_rate']) == graded
    report = (out / 'report.md').read_text()
    assert '## Time-to-collision horizons' in report
    assert '| RiskMonitor |' in report and 'Closed loop' in report
    assert '## Calibration' in report and '## Threshold modes' in report
    for plot in ('pr_curves_nominal', 'pr_curves_critical', 'closed_loop_collision_rate',
                 'ablations', 'learning_curve'):
        assert (out / 'plots' / f'{plot}.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    # One stage again on its own: it reads the others from --out and rewrites results.json.
    before = (out / 'stages' / 'ablations.json').read_text()
    again = subprocess.run(
        [sys.executable, '-m', 'riskmonitor_ros.cli.main', 'bench', 'paper', '--quick',
         '--out', str(out), '--stages', 'regression', '--quiet'],
        env=ros_env(domain), capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stdout[-3000:] + again.stderr[-3000:]
    assert (out / 'stages' / 'ablations.json').read_text() == before
    rerun = json.loads((out / 'results.json').read_text())
    assert rerun['stages_run'] == ['regression'] and rerun['ablations'] == results['ablations']
