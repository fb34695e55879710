"""The simulator's worker pool fails loudly when a worker cannot start, instead of hanging."""
import subprocess
import sys

SCRIPT = '''
from riskmonitor_bench.sim import generate

def bad_init():
    raise ValueError('bad setting of the worker')

if __name__ == '__main__':
    list(generate.imap_pool(abs, [1, 2, 3, 4], 2, bad_init, ()))
'''


def test_a_failing_initializer_fails_the_run_instead_of_hanging(tmp_path):
    script = tmp_path / 'pool.py'
    script.write_text(SCRIPT)
    # multiprocessing.Pool replaces a worker whose initializer raised, for ever: without the
    # guard this run would hang until the timeout.
    result = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode != 0
    assert 'ValueError: bad setting of the worker' in result.stderr
