"""Brake thresholds a vehicle team can reason about, from the checkpoint's validation risks.

Three modes, each computed from the calibrated risks of the validation frames that the
checkpoint stores (`record.info['thresholds']`), so that any budget can be asked for at start-up:
- `max_f1`: the F1-best threshold on validation frames (the paper's choice);
- `false_alarm`: the lowest threshold whose alarm rate on validation frames without a collision
  (the false-positive rate, frame by frame) is at most `false_alarm_budget`;
- `miss`: conformal risk control (Angelopoulos et al. 2024) of the missed-collision rate: with n
  validation collision frames and loss 1[risk < t], the largest t with
  (n R_n(t) + 1) / (n + 1) <= miss_budget, which bounds the expected miss rate on a new,
  exchangeable collision frame by the budget. It needs n >= 1 / miss_budget - 1.
No ROS.
"""
import math

import numpy as np

from riskmonitor_ros import metrics

MODES = ('max_f1', 'false_alarm', 'miss')
DEFAULT_FALSE_ALARM_BUDGET = 0.02  # brake on at most 2 % of safe frames
DEFAULT_MISS_BUDGET = 0.1  # miss at most 10 % of collision frames
DIGITS = 6  # stored risks are rounded to this many decimals


class ThresholdError(ValueError):
    """A threshold mode that the checkpoint's validation frames cannot support."""


def record_risks(labels, risks):
    """Return the JSON-ready thresholds record of validation labels and calibrated risks."""
    labels = np.asarray(labels, bool)
    risks = np.round(np.asarray(risks, np.float64), DIGITS)
    record = {'negative_risks': np.sort(risks[~labels]).tolist(),
              'positive_risks': np.sort(risks[labels]).tolist()}
    record['max_f1'] = max_f1_threshold(labels, risks)
    return record


def max_f1_threshold(labels, risks):
    """Return the F1-optimal threshold, or 0.5 without both classes."""
    labels = np.asarray(labels, bool)
    if labels.size == 0 or labels.all() or not labels.any():
        return 0.5
    return float(metrics.f1_threshold(labels, risks))


def false_alarm_threshold(negative_risks, budget):
    """Return the lowest t with mean(negative_risks >= t) <= budget."""
    if not 0.0 <= budget < 1.0:
        raise ThresholdError(f'false_alarm_budget must be in [0, 1), got {budget}')
    negatives = np.sort(np.asarray(negative_risks, np.float64))
    if negatives.size == 0:
        raise ThresholdError('false_alarm mode needs validation frames without a collision; '
                             'the checkpoint has none')
    allowed = math.floor(budget * negatives.size)  # alarms allowed among the negatives
    if allowed >= negatives.size:
        return 0.0
    # Brake at risk >= t: just above the (n - allowed)-th smallest risk leaves `allowed` over.
    return float(np.nextafter(negatives[negatives.size - allowed - 1], np.inf))


def miss_threshold(positive_risks, budget):
    """Return the conformal risk control threshold of the missed-collision rate (docstring)."""
    if not 0.0 < budget < 1.0:
        raise ThresholdError(f'miss_budget must be in (0, 1), got {budget}')
    positives = np.sort(np.asarray(positive_risks, np.float64))
    n = positives.size
    needed = math.ceil(1.0 / budget - 1.0)
    if n < needed:
        raise ThresholdError(f'miss mode with budget {budget} needs at least {needed} validation '
                             f'collision frames; the checkpoint has {n}')
    misses_allowed = math.floor(budget * (n + 1) - 1 + 1e-12)  # #{risk < t} <= this
    if misses_allowed >= n:
        return 1.0
    return float(positives[misses_allowed])


def threshold_for(thresholds, mode, false_alarm_budget=DEFAULT_FALSE_ALARM_BUDGET,
                  miss_budget=DEFAULT_MISS_BUDGET):
    """Return the brake threshold of `mode` from a checkpoint's thresholds record."""
    if mode not in MODES:
        raise ThresholdError(f'threshold_mode must be one of {MODES}, got {mode!r}')
    if mode == 'max_f1':
        return float(thresholds['max_f1'])
    if mode == 'false_alarm':
        return false_alarm_threshold(thresholds['negative_risks'], false_alarm_budget)
    return miss_threshold(thresholds['positive_risks'], miss_budget)


def checkpoint_threshold(record, mode='max_f1', false_alarm_budget=DEFAULT_FALSE_ALARM_BUDGET,
                         miss_budget=DEFAULT_MISS_BUDGET):
    """Return the threshold of `mode` for a CheckpointInfo; older checkpoints know max_f1 only."""
    stored = record.info.get('thresholds')
    if stored is None:
        if mode != 'max_f1':
            raise ThresholdError(f'{mode} mode needs a checkpoint with validation thresholds '
                                 '(written by this version of riskmonitor train); this one has '
                                 'only its max_f1 threshold')
        return float(record.threshold)
    return threshold_for(stored, mode, false_alarm_budget, miss_budget)
