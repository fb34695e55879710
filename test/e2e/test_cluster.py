"""score and sim generate on a real local Ray cluster (2 CPUs) against their local paths.

The cluster is started here, in the test process; the command lines run as their own
processes and connect to it by its address, as on a cluster started with `ray start`.
"""
import csv
import json
import os
from pathlib import Path
import subprocess
import sys

import numpy as np
import pytest

from riskmonitor_ros import bag, cluster, synthetic
from riskmonitor_ros.cli.main import main
from riskmonitor_ros.resources import DEFAULT_CHECKPOINT, SOURCE_BAGS

# One cluster for the module, in one xdist worker; a Ray cluster and its workers' start cost
# minutes on a 2-core machine, so the module is in `make test-all`, not `make test`.
pytestmark = [pytest.mark.xdist_group('ray'), pytest.mark.slow]
SAMPLES = [SOURCE_BAGS / 'sample_test', SOURCE_BAGS / 'sample_train']
TOPICS = bag.TOKEN_TOPICS + bag.PREDICTION_TOPICS + (bag.COLLISION_LOSS_STEPS_TOPIC,)


@pytest.fixture(scope='module')
def ray():
    """Return the ray module: the cluster extra, which `make test-all` installs.

    Imported here, not at the module's top, so that `make test`, which deselects these slow
    tests and does not install Ray, collects the module without skipping it.
    """
    return pytest.importorskip('ray')


@pytest.fixture(scope='module')
def address(ray):
    ray.init(num_cpus=2, include_dashboard=False, object_store_memory=300 * 2**20,
             log_to_driver=False)
    yield ray.get_runtime_context().gcs_address
    ray.shutdown()


def _cli(*argv, timeout=300):
    """Run `riskmonitor ARGV` as its own process; return the CompletedProcess."""
    return subprocess.run([sys.executable, '-m', 'riskmonitor_ros.cli.main', *map(str, argv)],
                          capture_output=True, text=True, timeout=timeout,
                          env={**os.environ, 'RAY_ADDRESS': ''})


def _rows(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def _error_lines(stderr):
    return [line for line in stderr.splitlines() if line.startswith('riskmonitor score:')]


def test_score_on_the_cluster_gives_the_local_outputs_and_reports_failing_bags(address, tmp_path):
    # One cluster run (each costs the workers' start: torch and the checkpoint) of a good bag
    # beside two that fail in their task: a readable bag whose tokens do not fit the checkpoint
    # and a file that is no MCAP. The good bag's outputs are the local run's; the others are
    # one error line each, and the run goes on.
    d16 = tmp_path / 'd16'
    synthetic.write_bag(d16, synthetic.SyntheticSpec(d=16, sequences=2, frames_per_sequence=3))
    garbage = tmp_path / 'garbage.mcap'
    garbage.write_bytes(b'not an mcap file at all' * 100)
    head = ['score', DEFAULT_CHECKPOINT]
    tail = ['--precision', 'fp32', '--bag-out', '--quiet']
    local = _cli(*head, SAMPLES[0], '--out', tmp_path / 'local', '--workers', '2', *tail)
    assert local.returncode == 0, local.stderr
    remote = _cli(*head, SAMPLES[0], d16, garbage, '--out', tmp_path / 'ray', *tail,
                  '--ray', address)
    assert remote.returncode == 1, remote.stderr
    errors = _error_lines(remote.stderr)
    assert len(errors) == 2 and 'd16' in errors[0] and 'garbage.mcap' in errors[1], errors
    assert '2 of 3 bag(s) failed' in remote.stdout
    a, b = _rows(tmp_path / 'local' / 'frames.csv'), _rows(tmp_path / 'ray' / 'frames.csv')
    frames = bag.read_info(SAMPLES[0]).message_counts[bag.PLAN_TOKEN_TOPIC]
    assert len(a) == len(b) == frames and {r['bag'] for r in b} == {str(SAMPLES[0])}
    risky = [k for k in a[0] if 'risk' in k]
    for x, y in zip(a, b):
        assert {k: v for k, v in x.items() if k not in risky} == {
            k: v for k, v in y.items() if k not in risky}  # stamps, labels, brakes, ...
        expected = [float(y[k]) for k in risky]
        assert [float(x[k]) for k in risky] == pytest.approx(expected, abs=1e-6)
    summaries = [json.loads((tmp_path / d / 'summary.json').read_text()) for d in ('local', 'ray')]
    assert summaries[1]['ray'] == {'address': address, 'cpus': 2}
    assert summaries[0]['ray'] is None and summaries[0]['failed'] == []
    failed = summaries[1]['failed']
    assert [f['bag'] for f in failed] == [str(d16), str(garbage)]
    assert [f['error'] for f in failed] == [e.split(': error: ', 1)[1] for e in errors]
    for s in summaries:
        for key in ('seconds', 'ray', 'plots', 'bags_out', 'failed'):
            s.pop(key)
    assert summaries[0] == summaries[1]
    plots = [sorted(p.name for p in (tmp_path / d).glob('*.png')) for d in ('local', 'ray')]
    assert plots[0] == plots[1] and len(plots[0]) >= 4
    name = 'sample_test_scores'
    mine, theirs = (list(bag.iter_messages(tmp_path / d / name)) for d in ('local', 'ray'))
    assert [m[:3] for m in mine] == [m[:3] for m in theirs] and mine
    assert [m[3].data for m in mine] == pytest.approx([m[3].data for m in theirs], abs=1e-6)


def test_sim_generate_on_the_cluster_writes_the_local_bag(address, tmp_path):
    argv = ['sim', 'generate', '--split', 'val', '--set', 'critical', '--runs', '2',
            '--max-agents', '2', '--quiet']
    local = _cli(*argv[:2], tmp_path / 'local', *argv[2:], '--workers', '1')
    assert local.returncode == 0, local.stderr
    remote = _cli(*argv[:2], tmp_path / 'ray', *argv[2:], '--ray', address)
    assert remote.returncode == 0, remote.stderr
    mine, theirs = (list(bag.iter_frames(tmp_path / d, topics=TOPICS)) for d in ('local', 'ray'))
    assert len(mine) == len(theirs) > 0
    for a, b in zip(mine, theirs):
        assert a.stamp_ns == b.stamp_ns
        for topic in TOPICS:
            assert np.array_equal(a.tensors[topic], b.tensors[topic]), topic
    infos = [bag.read_info(tmp_path / d).custom_data for d in ('local', 'ray')]
    assert infos[0] == infos[1]


def _crash_once(marker):
    """Kill this worker process the first time (a lost worker), return its pid the next."""
    marker = Path(marker)
    if not marker.exists():
        marker.write_text('crashed')
        os._exit(1)
    return os.getpid()


def _nothing():
    pass


def test_a_lost_worker_is_retried_and_results_keep_their_order(ray, address, tmp_path):
    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])  # test code to the workers
    here = cluster.RayCluster(address)
    assert here.cpus == 2
    markers = [tmp_path / f'm{i}' for i in range(4)]
    assert all(isinstance(pid, int) for pid in here.imap(_crash_once, markers, _nothing, ()))
    assert all(m.exists() for m in markers)  # every task crashed once and ran again
    assert list(here.imap(abs, [-3, 1, -2, 5, -8], _nothing, (), window=2)) == [3, 1, 2, 5, 8]
    errors = list(here.imap(bag.find_bags, [SOURCE_BAGS, tmp_path / 'none'], _nothing, (),
                            errors='return'))
    assert errors[0] == [SAMPLES[0], SAMPLES[1]]
    assert isinstance(errors[1], bag.BagError) and 'none' in str(errors[1])


def test_without_the_extra_ray_is_one_line_naming_it(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, 'ray', None)  # as if the cluster extra were not installed
    assert main(['score', str(DEFAULT_CHECKPOINT), str(SAMPLES[0]), '--out', str(tmp_path),
                 '--quiet', '--ray']) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "'cluster' extra" in err[0] and "'ray'" in err[0], err
