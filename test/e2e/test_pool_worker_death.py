"""A worker pool whose worker dies fails the run instead of hanging, and the closed loop's pool
gives the records of one process.

multiprocessing.Pool replaces a dead worker and waits for ever for the task it held, and a
worker that dies while it starts (before the initializer: re-running a script's unguarded top
level, unpickling its arguments) is replaced for ever too. Each script runs in a plain Python
process (not the pytest one), under a deadline: before the fix the first two hung until it.
"""
import os
import signal
import subprocess
import sys

import pytest

DEADLINE_S = 120  # a hang; each script takes a few seconds

KILLED_MID_TASK = '''
import os
import signal

from riskmonitor_bench.sim import generate


def die_on_three(item):
    if item == 3:
        os.kill(os.getpid(), signal.SIGKILL)  # as the OOM killer or a segfault would
    return item


if __name__ == '__main__':
    list(generate.imap_pool(die_on_three, [1, 2, 3, 4, 5, 6], 2, int, ()))
'''

# No `if __name__ == '__main__':` guard: every forkserver worker runs this top level again while
# it starts and dies in multiprocessing's bootstrapping check.
UNGUARDED_CLOSED_LOOP = '''
from riskmonitor_bench.evaluation import closed_loop

closed_loop.run_closed_loop('test', 'frontal', 1, policies=('planner', 'corridor'), workers=2,
                            progress=False, scenes=['frontal-00'])
'''

SAME_RECORDS = '''
from riskmonitor_bench.evaluation import closed_loop

TIMING = ('wall_s', 'policy_ms_per_frame', 'uopt_ms_per_frame')


def records(workers):
    return [{k: v for k, v in r.items() if k not in TIMING}
            for r in closed_loop.run_closed_loop(
                'test', 'frontal', 1, policies=('planner', 'oracle', 'corridor', 'riskmonitor'),
                workers=workers, progress=True, scenes=['frontal-00'])]


if __name__ == '__main__':
    one, two = records(1), records(2)
    assert len(one) == 4, len(one)
    assert [r['policy'] for r in one] == ['planner', 'oracle', 'corridor', 'riskmonitor']
    assert two == one
    print('same records', len(two))
'''


def _run(tmp_path, script):
    path = tmp_path / 'script.py'
    path.write_text(script)
    # Its own session: on a hang the whole group goes (the fork server and its workers are no
    # children of this process, and would outlive a killed script).
    process = subprocess.Popen([sys.executable, str(path)], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True, cwd=tmp_path,
                               start_new_session=True)
    try:
        stdout, stderr = process.communicate(timeout=DEADLINE_S)
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGKILL)
        stdout, stderr = process.communicate()
        pytest.fail(f'the pool hung ({DEADLINE_S} s); stderr ends: {stderr[-2000:]}')
    return subprocess.CompletedProcess(process.args, process.returncode, stdout, stderr)


def test_a_worker_killed_mid_task_fails_the_run_instead_of_hanging(tmp_path):
    result = _run(tmp_path, KILLED_MID_TASK)
    assert result.returncode != 0
    assert 'BrokenProcessPool' in result.stderr
    assert 'worker process of the pool died' in result.stderr


def test_an_unguarded_script_fails_the_closed_loop_instead_of_hanging(tmp_path):
    result = _run(tmp_path, UNGUARDED_CLOSED_LOOP)
    assert result.returncode != 0
    assert 'BrokenProcessPool' in result.stderr
    # The worker's own error says what to do; the parent's names the likely cause.
    assert 'bootstrapping phase' in result.stderr
    assert "__name__ == '__main__'" in result.stderr


def test_closed_loop_workers_give_the_records_of_one_process(tmp_path):
    # test_brake_protocol compares workers 1 and 2 too, inside pytest (whose main module is
    # guarded); this is the plain `python script.py` setting, every score kind's pickled spec.
    result = _run(tmp_path, SAME_RECORDS)
    assert result.returncode == 0, result.stderr[-3000:]
    assert 'same records 4' in result.stdout
