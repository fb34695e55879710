"""Test-session settings shared by every test module.

The tests come in three folders, each with its pytest marker: `unit` (pure pytest, no ROS
graph: `pytest test/unit`), `ros` (rclpy over Fast DDS on loopback, several processes, each
test on its own ROS_DOMAIN_ID) and `e2e` (the command line end to end, the colcon build).

`make test` runs the suite in two pytest-xdist workers (`--dist load`), which take the tests in
collection order. So the longest go first: started last, `bench paper --quick` (about 2.5 of
the suite's 10.5 serial minutes) would run alone at the end while the other worker idles.
(`--dist loadfile` would not help: it sends the files with the most tests first.)
"""
import os

import pytest

# riskmonitor_node processes fork from a server that imported the node once (node_process.py):
# about 70 node starts, 3 s of CPU each for torch's import alone on a 2-core AMD EPYC. The
# production start, `python -m riskmonitor_ros.node`, is what the tests that run that command
# themselves see (test_node's bad checkpoint, backend and precision tests).
os.environ.setdefault('RISKMONITOR_NODE_START', 'fork')

LONGEST_FIRST = ('test_bench_paper.py', 'test_demo.py')


LAYERS = ('unit', 'ros', 'e2e')


def pytest_collection_modifyitems(items):
    """Mark each test with its folder's layer; move the longest test files to the front."""
    for item in items:
        layer = item.path.parent.name
        if layer in LAYERS:
            item.add_marker(layer)

    def rank(item):
        name = item.path.name
        return LONGEST_FIRST.index(name) if name in LONGEST_FIRST else len(LONGEST_FIRST)
    items.sort(key=rank)  # sort is stable: the order within a rank is the collected one


SIM_EXTRA = ('gymnasium', 'highway_env', 'scipy')


@pytest.fixture
def without_sim_extra(tmp_path):
    """Return env -> env in which Python processes cannot import the 'sim' extra's packages.

    A `sitecustomize` on PYTHONPATH marks them absent (None in sys.modules) before any other
    import, as on a machine where only `.[cpu,ros]` was installed; child processes inherit it.
    The function's `packages` attribute names them.
    """
    site = tmp_path / 'without_sim_extra'
    site.mkdir()
    (site / 'sitecustomize.py').write_text(
        'import sys\n' + ''.join(f'sys.modules[{name!r}] = None\n' for name in SIM_EXTRA))

    def apply(env):
        env = dict(env)
        env['PYTHONPATH'] = os.pathsep.join(filter(None, [str(site), env.get('PYTHONPATH')]))
        return env
    apply.packages = SIM_EXTRA
    return apply
