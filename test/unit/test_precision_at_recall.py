"""The two readings of Pr@recall: the paper's (at a threshold) and the interpolated one."""
import numpy as np
import pytest
from sklearn import metrics as skm

from riskmonitor_ros import metrics

# Ten frames, scores 1.0 down to 0.1, ranked P N N P P N N N P N (4 positives). Operating
# points, top k frames alarmed:
#   k    1    2    3    4    5    6    7    8    9    10
#   tp   1    1    1    2    3    3    3    3    4    4
#   fp   0    1    2    2    2    3    4    5    5    6
#   rec .25  .25  .25  .50  .75  .75  .75  .75  1.0  1.0
#   prec 1   1/2  1/3  1/2  3/5  1/2  3/7  3/8  4/9  2/5
# Paper's reading, the first point (highest threshold) whose recall reaches X:
#   X = 0.3 and 0.5 -> k = 4, 1/2;  X = 0.7 -> k = 5, 3/5;  X = 1.0 -> k = 9, 4/9.
# Interpolated, the best precision over the points with recall >= X:
#   X = 0.3, 0.5, 0.7 -> k = 5, 3/5;  X = 1.0 -> k = 9, 4/9.
LABELS = np.array([1, 0, 0, 1, 1, 0, 0, 0, 1, 0])
SCORES = np.linspace(1.0, 0.1, 10)


def test_the_two_readings_differ_on_a_hand_computed_curve():
    paper = {level: metrics.precision_at_recall_threshold(LABELS, SCORES, level)
             for level in (0.3, 0.5, 0.7, 1.0)}
    interpolated = {level: metrics.precision_at_recall(LABELS, SCORES, level)
                    for level in (0.3, 0.5, 0.7, 1.0)}
    assert paper == pytest.approx({0.3: 1 / 2, 0.5: 1 / 2, 0.7: 3 / 5, 1.0: 4 / 9})
    assert interpolated == pytest.approx({0.3: 3 / 5, 0.5: 3 / 5, 0.7: 3 / 5, 1.0: 4 / 9})


def test_the_papers_reading_is_not_monotone_in_recall():
    assert (metrics.precision_at_recall_threshold(LABELS, SCORES, 0.3)
            < metrics.precision_at_recall_threshold(LABELS, SCORES, 0.7))
    # The interpolated reading never rises with the recall level.
    levels = np.linspace(0.05, 1.0, 20)
    interpolated = [metrics.precision_at_recall(LABELS, SCORES, x) for x in levels]
    assert np.all(np.diff(interpolated) <= 0)


def test_a_recall_level_is_reached_up_to_float_error():
    # 0.1 + 0.2 is 0.30000000000000004: still reached by 3 of 10 positives.
    labels = np.r_[np.ones(3), 0, np.ones(7), np.zeros(5)]
    scores = np.linspace(1.0, 0.0, labels.size)
    assert metrics.precision_at_recall_threshold(labels, scores, 0.1 + 0.2) == 1.0
    with pytest.raises(ValueError, match='recall level'):
        metrics.precision_at_recall_threshold(labels, scores, 1.5)


def test_tied_scores_are_one_operating_point():
    # Distinct scores 0.9 (P), 0.8 (P N), 0.5 (N), 0.3 (P N N); 3 positives. Points:
    #   threshold 0.9: tp 1, fp 0, recall 1/3, precision 1
    #   threshold 0.8: tp 2, fp 1, recall 2/3, precision 2/3
    #   threshold 0.5: tp 2, fp 2, recall 2/3, precision 1/2
    #   threshold 0.3: tp 3, fp 4, recall 1,   precision 3/7
    # At recall 0.5 the tie at 0.8 is alarmed whole: 2/3, whichever order the frames come in
    # (ranking its positive first would give precision 1 at recall 2/3).
    labels = np.array([1, 1, 0, 0, 1, 0, 0])
    scores = np.array([0.9, 0.8, 0.8, 0.5, 0.3, 0.3, 0.3])
    for order in (np.arange(7), np.array([0, 2, 1, 3, 6, 5, 4]), np.arange(7)[::-1]):
        pr = [metrics.precision_at_recall_threshold(labels[order], scores[order], x)
              for x in (0.3, 0.5, 0.7, 1.0)]
        assert pr == pytest.approx([1.0, 2 / 3, 3 / 7, 3 / 7])


@pytest.mark.parametrize('seed, decimals', [(0, None), (1, 1), (2, 2)])
def test_papers_reading_is_scikit_learns_curve_at_the_largest_threshold(seed, decimals):
    rng = np.random.default_rng(seed)
    labels = rng.uniform(size=300) < 0.25
    scores = labels * 0.4 + rng.uniform(size=300)
    if decimals is not None:
        scores = np.round(scores, decimals)  # ties
    precision, recall, thresholds = skm.precision_recall_curve(labels, scores)
    # scikit-learn's thresholds ascend; its last point (precision 1, recall 0) has none.
    precision, recall = precision[:-1], recall[:-1]
    for level in (0.1, 0.3, 0.5, 0.7, 0.9, 1.0):
        reaching = recall >= level - 1e-12
        expected = precision[reaching][np.argmax(thresholds[reaching])]
        assert metrics.precision_at_recall_threshold(labels, scores, level) == pytest.approx(
            expected)
        assert metrics.precision_at_recall(labels, scores, level) == pytest.approx(
            precision[reaching].max())


def test_report_keys_carry_both_readings():
    report = metrics.classification_report(LABELS, SCORES)
    assert {k: report[k] for k in ('pr30', 'pr50', 'pr70', 'pr100')} == pytest.approx(
        {'pr30': 1 / 2, 'pr50': 1 / 2, 'pr70': 3 / 5, 'pr100': 4 / 9})
    assert {k: report[k] for k in ('pr30_interp', 'pr50_interp', 'pr70_interp')} == (
        pytest.approx({'pr30_interp': 3 / 5, 'pr50_interp': 3 / 5, 'pr70_interp': 3 / 5}))
    assert 'pr100_interp' not in report
    one_class = metrics.classification_report([0, 0], [0.1, 0.2])
    assert not [k for k in one_class if k.startswith('pr')]
