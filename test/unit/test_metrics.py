import numpy as np
import pytest
from sklearn import metrics as skm

from riskmonitor_ros import metrics


def _data(seed, n=400, ties=False):
    rng = np.random.default_rng(seed)
    labels = rng.uniform(size=n) < 0.2
    scores = np.clip(labels * 0.3 + rng.uniform(size=n), 0, 1)
    if ties:
        scores = np.round(scores, 1)
    return labels, scores


@pytest.mark.parametrize('seed,ties', [(0, False), (1, True), (2, True)])
def test_auroc_and_ap_match_scikit_learn(seed, ties):
    labels, scores = _data(seed, ties=ties)
    assert metrics.auroc(labels, scores) == pytest.approx(skm.roc_auc_score(labels, scores))
    assert metrics.average_precision(labels, scores) == pytest.approx(
        skm.average_precision_score(labels, scores))


def test_precision_at_recall_matches_scikit_learn_curve():
    labels, scores = _data(3, ties=True)
    precision, recall, _ = skm.precision_recall_curve(labels, scores)
    for level in (0.3, 0.5, 0.7, 1.0):
        expected = precision[recall >= level].max()
        assert metrics.precision_at_recall(labels, scores, level) == pytest.approx(expected)


def test_hand_computed_values():
    labels = np.array([1, 0, 1, 0, 0])
    scores = np.array([0.9, 0.8, 0.7, 0.2, 0.1])
    # Ranking: P N P N N. Pairs (pos > neg): 0.9 beats 3 negatives, 0.7 beats 2 -> 5 / 6.
    assert metrics.auroc(labels, scores) == pytest.approx(5 / 6)
    # AP = 0.5 * 1 + 0.5 * (2 / 3).
    assert metrics.average_precision(labels, scores) == pytest.approx(0.5 + 1 / 3)
    assert metrics.precision_at_recall(labels, scores, 0.5) == pytest.approx(1.0)
    assert metrics.precision_at_recall(labels, scores, 1.0) == pytest.approx(2 / 3)
    # Perfect ranking and pure chance extremes.
    assert metrics.auroc([0, 0, 1, 1], [0.1, 0.2, 0.8, 0.9]) == 1.0
    assert metrics.auroc([0, 1, 0, 1], [0.5, 0.5, 0.5, 0.5]) == 0.5


def test_ece_hand_computed():
    # Bin [0.1, 0.2): risks 0.1, 0.1, no collision -> |0 - 0.1| weight 2/4.
    # Bin [0.9, 1.0]: risks 0.9, 0.9, one collision -> |0.5 - 0.9| weight 2/4.
    ece = metrics.expected_calibration_error([0, 0, 1, 0], [0.1, 0.1, 0.9, 0.9])
    assert ece == pytest.approx(0.5 * 0.1 + 0.5 * 0.4)
    assert metrics.expected_calibration_error([1, 0], [1.0, 0.0]) == 0.0


def test_recall_at_false_alarm_rate_and_f1_threshold():
    labels = np.array([1, 1, 0, 1, 0, 0, 0, 0])
    scores = np.array([0.9, 0.8, 0.7, 0.6, 0.3, 0.2, 0.1, 0.05])
    assert metrics.recall_at_false_alarm_rate(labels, scores, 0.0) == pytest.approx(2 / 3)
    assert metrics.recall_at_false_alarm_rate(labels, scores, 0.2) == pytest.approx(1.0)
    assert metrics.f1_threshold(labels, scores) == pytest.approx(0.6)


def test_report_without_both_classes_has_only_calibration():
    report = metrics.classification_report([0, 0, 0], [0.1, 0.2, 0.3])
    assert 'auroc' not in report and report['positives'] == 0
    assert report['ece'] == pytest.approx(0.2)


def test_invalid_inputs_are_refused():
    with pytest.raises(ValueError, match='differ'):
        metrics.auroc([0, 1], [0.1])
    with pytest.raises(ValueError, match='NaN'):
        metrics.auroc([0, 1], [0.1, np.nan])
    with pytest.raises(ValueError, match='both'):
        metrics.auroc([1, 1], [0.1, 0.2])
    with pytest.raises(ValueError, match='recall level'):
        metrics.precision_at_recall([0, 1], [0.1, 0.2], 0.0)
