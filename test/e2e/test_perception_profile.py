"""The `uniad` perception profile measured against UniAD's published figures, end to end.

The profile's free parameters were fitted on nominal *train* scenes
(scripts/fit_perception_profile.py); here the simulated stack drives *val* scenes on a fixed
seed and must reproduce the figures within the tolerances stated in docs/benchmark_world.md:
AMOTA and recall within 0.05, AMOTP within 0.1 m, ID switches per object within a factor 2
(the target is a lower bound on UniAD's rate, and 24 runs see a handful of switches).
"""
import json

import pytest

from riskmonitor_ros.cli.main import main
from riskmonitor_bench import resources
from riskmonitor_bench.sim import generate, perception_stats
from riskmonitor_bench.sim.perception import perception_profile

TARGET = perception_stats.UNIAD_FIGURES


@pytest.fixture(scope='module')
def uniad():
    specs = generate.run_specs('val', 'nominal', 24, 0)
    return perception_stats.measure(perception_profile('uniad'), specs, None, workers=1,
                                    progress=False)


def test_uniad_profile_reproduces_the_published_tracking_figures(uniad):
    assert uniad['amota'] == pytest.approx(TARGET['amota'], abs=0.05)
    assert uniad['recall'] == pytest.approx(TARGET['recall'], abs=0.05)
    assert uniad['amotp_m'] == pytest.approx(TARGET['amotp_m'], abs=0.1)
    ratio = uniad['id_switches_per_object'] / TARGET['id_switches_per_object']
    assert 0.5 <= ratio <= 2.0


def test_the_ideal_stack_is_far_better(uniad):
    specs = generate.run_specs('val', 'nominal', 8, 0)
    ideal = perception_stats.measure(perception_profile('ideal'), specs, None, workers=1,
                                     progress=False)
    assert ideal['recall'] > uniad['recall'] + 0.25
    assert ideal['amota'] > uniad['amota'] + 0.15


def test_perception_stats_command(tmp_path, capsys):
    out = tmp_path / 'stats.json'
    assert main(['sim', 'perception-stats', '--runs', '2', '--workers', '1', '--quiet',
                 '--json', str(out)]) == 0
    table = capsys.readouterr().out
    assert 'min_ade_m' in table and 'amota' in table
    record = json.loads(out.read_text())
    assert record['perception']['profile'] == resources.DEFAULT_PERCEPTION  # the default world
    assert record['figures']['runs'] == 2 and record['figures']['forecast_agents'] > 0


def test_a_planner_of_another_perception_is_refused(capsys):
    # The ideal planner was trained under `ideal`: one clear line, exit 1, no traceback.
    assert main(['sim', 'perception-stats', '--perception', 'uniad', '--runs', '1',
                 '--planner', str(resources.PLANNERS['ideal'])]) == 1
    err = capsys.readouterr().err
    assert "trained under perception 'ideal'" in err and 'Traceback' not in err


def test_the_bundled_planners_were_trained_under_their_profiles():
    from riskmonitor_bench.sim.pipeline import planner_perception
    from riskmonitor_bench.sim.planner import load_planner

    for profile, path in resources.PLANNERS.items():
        assert planner_perception(load_planner(path)[1]) == profile
