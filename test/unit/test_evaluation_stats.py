"""The paper's set balancing (an integer program) and the scene bootstrap, on known cases."""
import itertools

import numpy as np
import pytest

from riskmonitor_bench.evaluation.balance import balance_runs
from riskmonitor_bench.evaluation.bootstrap import bootstrap, resample_index


def _brute_force(frames, collisions, min_runs, low, high, max_runs):
    """Return (spread, total runs) of the best prefixes by enumeration (most runs), or None."""
    best = None
    ranges = [range(min_runs, len(t) + 1) for t in frames]
    for runs in itertools.product(*ranges):
        t = sum(sum(f[:r]) for f, r in zip(frames, runs))
        c = sum(sum(k[:r]) for k, r in zip(collisions, runs))
        if sum(runs) <= max_runs and low <= c / t <= high:
            key = (max(runs) - min(runs), -sum(runs))
            best = key if best is None or key < best else best
    return best and (best[0], -best[1])


def _runs(rng, n_runs, frames, share):
    t = rng.integers(frames - 3, frames + 4, n_runs).astype(float)
    return t, np.minimum(t, rng.binomial(t.astype(int), share)).astype(float)


@pytest.mark.parametrize('seed, shares', [
    (0, (0.7, 0.15, 0.5)),  # one scene above half, one far below
    (1, (0.2, 0.9, 0.55)),
    (2, (0.5, 0.5)),
    (3, (0.8, 0.05, 0.3, 0.6)),
])
def test_balance_matches_brute_force(seed, shares):
    rng = np.random.default_rng(seed)
    scenes = [_runs(rng, 9, 10, s) for s in shares]
    frames, collisions = [t for t, _ in scenes], [c for _, c in scenes]
    solution = balance_runs(frames, collisions, min_runs=3, low=0.46, high=0.54, max_runs=30)
    spread, total = _brute_force(frames, collisions, 3, 0.46, 0.54, 30)
    assert solution.spread == spread and solution.runs.sum() == total
    assert np.all(solution.runs >= 3)
    # The chosen prefixes' share, counted exactly, is inside the band.
    t = sum(f[:r].sum() for f, r in zip(frames, solution.runs))
    c = sum(k[:r].sum() for k, r in zip(collisions, solution.runs))
    assert 0.46 <= c / t <= 0.54 and solution.collision_share == pytest.approx(c / t)
    assert solution.frames == t


def test_balance_without_a_solution_is_one_clear_error():
    low = [np.full(5, 10.0), np.full(5, 10.0)], [np.full(5, 1.0), np.full(5, 2.0)]
    with pytest.raises(ValueError, match='no run counts give a collision share'):
        balance_runs(*low, min_runs=3)  # every scene below 46 %
    with pytest.raises(ValueError, match='collision frames <= frames'):
        balance_runs([np.array([10.0])], [np.array([11.0])], min_runs=1)
    with pytest.raises(ValueError, match='fewer than min_runs'):
        balance_runs([np.full(2, 10.0)], [np.full(2, 5.0)], min_runs=3)


def test_bootstrap_of_a_mean_matches_the_normal_theory():
    # Frames are i.i.d. N(2, 1) and each is its own group: the 95 % interval of the mean is
    # 2 +- 1.96 / sqrt(n) up to Monte-Carlo error.
    rng = np.random.default_rng(0)
    n = 400
    x = rng.normal(2.0, 1.0, n)
    ci = bootstrap(lambda index: {'mean': x[index].mean()}, n, np.arange(n), n_boot=2000)
    low, high = ci['mean']
    assert high - low == pytest.approx(2 * 1.96 / np.sqrt(n), rel=0.1)
    assert low < x.mean() < high and ci['_replicates']['mean'] == 2000


def test_bootstrap_resamples_whole_scenes():
    # Two scenes of very different values: a frame bootstrap would be narrow, a scene
    # bootstrap spans from one scene's value to the other's.
    x = np.r_[np.zeros(50), np.ones(50)]
    groups = np.r_[np.zeros(50, int), np.ones(50, int)]
    ci = bootstrap(lambda index: {'mean': x[index].mean()}, 100, groups, n_boot=500)
    assert ci['mean'] == (0.0, 1.0)
    index = resample_index(groups, np.random.default_rng(1))
    assert index.size == 100 and len(set(groups[index[:50]])) == 1  # a drawn scene comes whole


class _Draws:
    """A stand-in for a numpy Generator whose integers() returns the draws it was given."""

    def __init__(self, *draws):
        self.draws = list(draws)

    def integers(self, low, high, size):
        draw = np.asarray(self.draws.pop(0))
        assert draw.size == size and low <= draw.min() and draw.max() < high
        return draw


def test_resampled_index_is_the_drawn_scenes_frames_in_draw_order():
    # Scenes 5, 7 and 9, their frames interleaved: scene 5 owns frames 0 and 2, scene 7 frames
    # 1 and 4, scene 9 frame 3. Drawing scenes 9, 5, 9 gives their frames, in that order.
    groups = np.array([5, 7, 5, 9, 7])
    index = resample_index(groups, _Draws([2, 0, 2]))
    np.testing.assert_array_equal(index, [3, 0, 2, 3])
    # Two stages: inside each drawn scene its runs are drawn too (scene 5's runs 10 and 11).
    runs = np.array([10, 20, 11, 30, 20])
    index = resample_index(groups, _Draws([0, 1, 0], [1, 1], [0], [0, 0]), runs=runs)
    np.testing.assert_array_equal(index, [2, 2, 1, 4, 0, 0])


def test_bootstrap_skips_undefined_replicates_and_counts_them():
    x = np.r_[np.zeros(10), np.ones(10)]
    groups = np.r_[np.zeros(10, int), np.ones(10, int)]

    def statistic(index):
        both = 0 < x[index].sum() < index.size
        return {'defined_when_both': x[index].mean() if both else None}

    ci = bootstrap(statistic, 20, groups, n_boot=400, seed=3)
    assert 100 < ci['_replicates']['defined_when_both'] < 300  # about half the replicates
    assert ci['defined_when_both'] == (0.5, 0.5)


def test_two_stage_bootstrap_resamples_runs_inside_scenes():
    runs = np.repeat(np.arange(6), 5)  # 6 runs of 5 frames, in 2 scenes
    groups = runs // 3
    index = resample_index(groups, np.random.default_rng(0), runs=runs)
    assert index.size == 30
    for start in range(0, 30, 5):  # runs stay whole
        assert len(set(runs[index[start:start + 5]])) == 1
