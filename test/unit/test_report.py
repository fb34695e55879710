"""The paper report's plots on sets with and without collision frames."""
from types import SimpleNamespace

import numpy as np

from riskmonitor_bench.evaluation.report import pr_curves_plot

PNG = b'\x89PNG\r\n\x1a\n'


def _set(labels):
    return SimpleNamespace(name='nominal', frames=SimpleNamespace(labels=np.asarray(labels)))


def test_pr_curves_plot_draws_every_method(tmp_path):
    labels = np.arange(40) % 5 == 0
    scores = {('nominal', 'A'): labels + 0.1, ('nominal', 'B'): np.linspace(0, 1, 40)}
    path = tmp_path / 'pr.png'
    pr_curves_plot(scores, _set(labels), ['A', 'B'], path)
    assert path.read_bytes()[:8] == PNG


def test_pr_curves_plot_of_a_set_without_collision_frames_says_so(tmp_path):
    # A small run's test set can hold no collision frame; the report is still written.
    labels = np.zeros(30, bool)
    path = tmp_path / 'pr.png'
    pr_curves_plot({('nominal', 'A'): np.linspace(0, 1, 30)}, _set(labels), ['A'], path)
    assert path.read_bytes()[:8] == PNG
