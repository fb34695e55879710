"""The one-command demo end to end: node process, replay over Fast DDS, report, plots."""
import json
import subprocess
import sys

from ros_harness import next_domain_id, ros_env


def test_demo_on_the_bundled_bags_and_checkpoint(tmp_path, without_sim_extra):
    # As `make demo` on a fresh clone: the 'sim' extra (highway-env, scipy) is not installed.
    domain = next_domain_id()
    result = subprocess.run(
        [sys.executable, '-m', 'riskmonitor_ros.cli.main', 'demo', '--out', str(tmp_path),
         '--rate', '40', '--domain-id', str(domain), '--quiet'],
        env=without_sim_extra(ros_env(domain)), capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout + result.stderr
    report = json.loads((tmp_path / 'report.json').read_text())
    assert report['frames_missing'] == 0
    assert report['frames_scored_by_node'] == report['frames_played'] > 100
    # the node and offline scoring run the same folded model: fp32 to float rounding
    assert report['max_abs_diff_node_vs_offline'] <= {'fp32': 2e-6, 'bf16': 2e-3}[
        report['precision']]
    assert report['brake_mismatches'] == 0
    assert report['node_counters']['rejected'] == '0'
    assert report['summary']['metrics']['auroc'] > 0.6  # the bundled checkpoint beats chance
    for plot in report['plots']:
        with open(plot, 'rb') as f:
            assert f.read(8) == b'\x89PNG\r\n\x1a\n'
    assert 'AUROC' in result.stdout and 'node latency' in result.stdout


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
