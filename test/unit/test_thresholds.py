"""Threshold modes: hand-made cases, the conformal guarantee on fresh draws, old checkpoints."""
import numpy as np
import pytest

from riskmonitor_ros import thresholds
from riskmonitor_ros.checkpoint import CheckpointInfo
from riskmonitor_ros.model import ModelConfig


def test_false_alarm_threshold_allows_the_budget_of_negatives():
    negatives = np.arange(1, 11) / 10  # 0.1 ... 1.0
    t = thresholds.false_alarm_threshold(negatives, 0.2)  # two alarms allowed
    assert np.sum(negatives >= t) == 2 and 0.8 < t <= 0.9
    assert thresholds.false_alarm_threshold(negatives, 0.0) > 1.0 - 1e-12  # none allowed
    assert np.sum(negatives >= thresholds.false_alarm_threshold(negatives, 0.25)) == 2


def test_miss_threshold_by_hand_and_refused_with_the_count_needed():
    positives = np.arange(1, 20) / 20  # 19 frames
    # n = 19, budget 0.1: misses allowed floor(0.1 * 20 - 1) = 1: the second smallest risk.
    assert thresholds.miss_threshold(positives, 0.1) == pytest.approx(0.10)
    with pytest.raises(thresholds.ThresholdError, match='at least 9 validation collision'):
        thresholds.miss_threshold(positives[:5], 0.1)


def test_the_conformal_threshold_meets_its_miss_budget_on_fresh_draws():
    rng = np.random.default_rng(0)
    budget, n, trials = 0.1, 49, 4000
    misses = []
    for _ in range(trials):
        calibration = rng.beta(2.0, 3.0, n)
        t = thresholds.miss_threshold(calibration, budget)
        misses.append(rng.beta(2.0, 3.0) < t)  # a fresh, exchangeable collision frame
    rate = float(np.mean(misses))
    se = np.sqrt(budget * (1 - budget) / trials)
    # Conformal risk control: budget - 1/(n+1) <= E[miss] <= budget.
    assert budget - 1 / (n + 1) - 3 * se <= rate <= budget + 3 * se


def test_record_risks_and_threshold_for_each_mode():
    rng = np.random.default_rng(1)
    labels = rng.random(400) < 0.2
    risks = np.where(labels, rng.beta(4, 2, 400), rng.beta(2, 4, 400))
    record = thresholds.record_risks(labels, risks)
    assert len(record['negative_risks']) == (~labels).sum()
    assert thresholds.threshold_for(record, 'max_f1') == record['max_f1']
    t = thresholds.threshold_for(record, 'false_alarm', false_alarm_budget=0.05)
    assert np.mean(np.round(risks[~labels], 6) >= t) <= 0.05
    t = thresholds.threshold_for(record, 'miss', miss_budget=0.1)
    assert np.mean(np.round(risks[labels], 6) < t) <= 0.1
    with pytest.raises(thresholds.ThresholdError, match='threshold_mode must be one of'):
        thresholds.threshold_for(record, 'sometimes')


def test_an_older_checkpoint_knows_max_f1_only():
    record = CheckpointInfo(ModelConfig(d=8, n_modes=2), 0.37, {})
    assert thresholds.checkpoint_threshold(record, 'max_f1') == 0.37
    with pytest.raises(thresholds.ThresholdError, match='only its max_f1 threshold'):
        thresholds.checkpoint_threshold(record, 'miss')
