"""The fault benchmark's faults at small counts, against a real riskmonitor_node over Fast DDS.

Each test runs one fault of riskmonitor_bench.evaluation.faults / recording_faults (the code
`benchmarks/bench_faults.py` runs at full counts) and asserts what the node and the bag must do.
The faults of the table that test_node.py covers one by one (wrong encoding, step and size,
NaN, Inf, too many agents, a stall, a half frame, stamps jumping back) are not repeated here.
"""
import subprocess
import sys

import pytest
from ros_harness import next_domain_id

from riskmonitor_bench.evaluation import faults, recording_faults

pytestmark = pytest.mark.xdist_group('faults')  # one node for the module, in one worker


@pytest.fixture(scope='module')
def rig(tmp_path_factory):
    with faults.Rig(next_domain_id(), tmp_path_factory.mktemp('faults')) as r:
        yield r


def test_a_50_mb_message_is_refused_with_a_brake_and_scoring_goes_on(rig):
    out = faults.run_injected(rig, '50 MB message', 1)
    assert out.braked_every_time and out.alive
    assert out.lost == 0 and out.counters['rejected'] == 1


def test_a_burst_at_ten_times_the_rate_is_scored_frame_by_frame(rig):
    out = faults.burst(rig, 1, seconds=3.0)
    assert out.alive and out.figures['burst_frames'] == 300
    assert out.lost == 0 and out.figures['false_brakes'] == 0
    assert out.counters['rejected'] == 0


def test_a_starved_cpu_still_scores_every_frame_and_brakes_on_a_stall(rig):
    out = faults.starved(rig, 1, seconds=2.0)
    assert out.braked_every_time and out.alive
    assert out.lost == 0 and out.figures['sent'] == 20


def test_lossy_best_effort_input_scores_exactly_the_complete_frames(rig):
    out = faults.lossy(rig, 1, seconds=5.0)
    f = out.figures
    assert out.alive and 20 < f['complete'] < f['sent'] == 50
    assert f['scored'] == f['complete'] and f['unexpected'] == 0  # none lost, none invented
    assert out.counters['unmatched'] > 0  # the halves without their other are counted
    assert f['brakes_due'] <= f['brake_episodes'] <= f['brakes_may']


def test_a_killed_node_started_again_commands_the_brake_topic_again(rig):
    out = faults.node_restart(rig, 1)
    (gap,) = out.figures['kill_to_command_ms']
    assert 0 < gap < 60_000
    assert rig.planner.first_brake_after(0.0) is not None  # the new node answers
    assert faults.run_injected(rig, 'planner stalls 1.5 s', 1).braked_every_time


def test_a_killed_recorder_leaves_a_bag_that_plays_all_but_its_last_chunk(rig):
    out = recording_faults.recorder_killed(rig, 1, seconds=2.0)
    f = out.figures
    assert f['prefix'] == [True] and f['played_and_scored'] == [True]
    assert 0 <= f['lost_frames'][0] <= f['bound_frames']
    assert out.alive


def test_a_full_disk_stops_the_recorder_with_one_line_and_the_bag_plays(rig):
    out = recording_faults.disk_full(rig, 1, size_bytes=128 * 1024)
    f = out.figures
    (line,) = f['error_lines'][0]
    assert line.startswith('riskmonitor record: error: ') and 'cannot write' in line
    assert '--allow-truncated' in line
    assert f['prefix'] == [True] and f['played_and_scored'] == [True]
    assert 0 <= f['lost_frames'][0] <= f['bound_frames']
    assert out.alive


def test_the_file_size_limit_stands_in_for_a_full_disk_where_mounting_is_not_allowed(tmp_path):
    """The fallback of full_disk: a write past RLIMIT_FSIZE fails (EFBIG), it does not kill."""
    code = ('import errno, sys\n'
            'try:\n'
            '    open(sys.argv[1], "wb").write(b"x" * 70000)\n'
            'except OSError as e:\n'
            '    sys.exit(3 if e.errno == errno.EFBIG else 4)\n')
    result = subprocess.run([sys.executable, '-c', code, str(tmp_path / 'f')],
                            preexec_fn=recording_faults.limit_file_size(65536))
    assert result.returncode == 3
    assert (tmp_path / 'f').stat().st_size == 65536
