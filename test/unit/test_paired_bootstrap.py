"""The paired, stratified scene bootstrap of a difference between two methods."""
import numpy as np
import pytest

from riskmonitor_bench.evaluation.bootstrap import (paired_difference, ranking_statistics,
                                                    resample_index)


def _scenes(seed, n_scenes, frames=20, n_strata=4):
    """Return (labels, groups, strata, runs): scenes of two runs with their own collision rate."""
    rng = np.random.default_rng(seed)
    groups = np.repeat(np.arange(n_scenes), frames)
    strata = groups % n_strata
    runs = groups * 2 + np.tile(np.arange(frames) * 2 // frames, n_scenes)
    labels = rng.uniform(size=groups.size) < rng.uniform(0.1, 0.6, n_scenes)[groups]
    return labels, groups, strata, runs


def test_a_known_difference_is_found_and_covered():
    # A ranks every collision above every other frame, B is pure noise: in the population
    # AUROC 1 vs 0.5, AP 1 vs the collision rate (0.35), recall at 5 % false alarms 1 vs 0.05.
    labels, groups, strata, runs = _scenes(0, 40)
    rng = np.random.default_rng(1)
    scores_a = labels + rng.normal(0, 0.05, labels.size)
    scores_b = rng.uniform(size=labels.size)
    out = paired_difference(ranking_statistics, scores_a, scores_b, labels, groups, strata,
                            n_boot=300, runs=runs)
    assert sorted(out) == ['ap', 'auroc', 'recall_at_fpr5']
    truth = {'auroc': 0.5, 'ap': 1 - 0.35, 'recall_at_fpr5': 0.95}
    for name, true_difference in truth.items():
        low, high = out[name]['interval']
        assert out[name]['excludes_zero'] and low > 0
        assert low <= true_difference <= high
        assert low <= out[name]['difference'] <= high
        assert out[name]['replicates'] == 300


def test_a_method_against_itself_differs_by_exactly_zero_on_every_replicate():
    labels, groups, strata, runs = _scenes(2, 12)
    scores = labels + np.random.default_rng(3).normal(0, 1, labels.size)
    # level 1: the interval is the replicates' (min, max).
    out = paired_difference(ranking_statistics, scores, scores, labels, groups, strata,
                            n_boot=200, runs=runs, level=1.0)
    for name in ('auroc', 'ap', 'recall_at_fpr5'):
        assert out[name]['difference'] == 0.0 and out[name]['interval'] == (0.0, 0.0)
        assert not out[name]['excludes_zero'] and out[name]['replicates'] == 200


def test_replicates_with_one_class_are_skipped():
    # One scene of collisions among five without: a replicate without it has one class.
    labels = np.repeat([True, False, False, False, False, False], 10)
    groups = np.repeat(np.arange(6), 10)
    rng = np.random.default_rng(4)
    out = paired_difference(ranking_statistics, labels + rng.uniform(size=60),
                            rng.uniform(size=60), labels, groups, None, n_boot=200)
    # P(scene 0 never drawn in 6 draws) = (5/6) ** 6, about a third.
    assert 100 < out['auroc']['replicates'] < 170
    assert out['auroc']['replicates'] == out['ap']['replicates']


def test_stratification_keeps_every_strata_scene_count():
    # Strata of 2, 5 and 9 scenes, each scene two runs of 2 frames: a drawn scene is 4 frames
    # whichever runs are drawn in it, so a stratum's frames count its drawn scenes.
    n_scenes = np.array([2, 5, 9])
    groups = np.repeat(np.arange(n_scenes.sum()), 4)
    strata = np.repeat(np.repeat(['cut_in', 'merge', 'pedestrian'], n_scenes), 4)
    runs = np.repeat(np.arange(2 * n_scenes.sum()), 2)
    rng = np.random.default_rng(5)
    unstratified = set()
    for _ in range(200):
        for index in (resample_index(groups, rng, strata=strata),
                      resample_index(groups, rng, runs=runs, strata=strata)):
            _, frames = np.unique(strata[index], return_counts=True)
            assert np.array_equal(frames, 4 * n_scenes)
        _, frames = np.unique(strata[resample_index(groups, rng)], return_counts=True)
        unstratified.add(tuple(frames))
    assert len(unstratified) > 1  # without strata the mix of types varies

    # The same through paired_difference: the statistic counts each stratum's frames.
    code = np.searchsorted(['cut_in', 'merge', 'pedestrian'], strata).astype(float)

    def per_stratum(labels, scores):
        return {f'frames{k}': float(np.sum(scores == k)) for k in range(3)}

    out = paired_difference(per_stratum, code, np.full(code.size, -1.0), np.zeros(code.size),
                            groups, strata, n_boot=100, level=1.0)
    for k, n in enumerate(n_scenes):
        assert out[f'frames{k}']['interval'] == (4.0 * n, 4.0 * n)


def test_stratified_scenes_must_lie_in_one_stratum():
    with pytest.raises(ValueError, match='more than one stratum'):
        resample_index([0, 0, 1], np.random.default_rng(0), strata=['a', 'b', 'b'])
    with pytest.raises(ValueError, match='one entry per frame'):
        resample_index([0, 0, 1], np.random.default_rng(0), strata=['a', 'b'])


def _width(n_scenes, seed=0):
    labels, groups, strata, runs = _scenes(seed, n_scenes)
    rng = np.random.default_rng(seed + 100)
    out = paired_difference(ranking_statistics, labels + rng.normal(0, 1, labels.size),
                            rng.uniform(size=labels.size), labels, groups, strata, n_boot=200,
                            runs=runs)
    low, high = out['auroc']['interval']
    return high - low


def test_the_interval_narrows_as_scenes_grow():
    # Sixteen times the scenes: about 4 times narrower (the ratio is 0.23 to 0.55 over seeds
    # 0 to 19, the small set's interval being noisy itself).
    assert _width(160) < 0.6 * _width(10)


def test_the_replicates_are_determined_by_the_seed():
    labels, groups, strata, runs = _scenes(6, 12)
    rng = np.random.default_rng(7)
    args = (ranking_statistics, labels + rng.normal(0, 1, labels.size),
            rng.uniform(size=labels.size), labels, groups, strata)
    first = paired_difference(*args, n_boot=100, seed=11, runs=runs)
    assert paired_difference(*args, n_boot=100, seed=11, runs=runs) == first
    assert paired_difference(*args, n_boot=100, seed=12, runs=runs) != first
