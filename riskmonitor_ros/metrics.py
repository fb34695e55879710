"""Binary collision-risk metrics of the paper's tables: AUROC, AP, Pr@recall, plus calibration.

Plain numpy, no ROS and no torch. Ties in the scores are handled the way scikit-learn does
(one operating point per distinct score), which the tests cross-check.

Pr@recall X has two readings. The paper's (`precision_at_recall_threshold`, the report's
'prXX') is the precision at the highest threshold whose recall reaches X: the operating point
a monitor tuned to catch X of the collisions runs at. It is not monotone in X. The interpolated
one (`precision_at_recall`, the report's 'prXX_interp') is the best precision at any recall of
at least X, as in interpolated PR curves; it never rises with X.
"""
import numpy as np

RECALL_LEVELS = (0.3, 0.5, 0.7, 1.0)


def _check(labels, scores):
    labels = np.asarray(labels).astype(bool).ravel()
    scores = np.asarray(scores, dtype=np.float64).ravel()
    if labels.shape != scores.shape:
        raise ValueError(f'labels ({labels.size}) and scores ({scores.size}) differ in length')
    if labels.size == 0:
        raise ValueError('no samples')
    if not np.all(np.isfinite(scores)):
        raise ValueError('scores contain NaN or Inf')
    return labels, scores


def _counts_by_threshold(labels, scores):
    """Return (true positives, false positives, threshold) per distinct score, high to low."""
    order = np.argsort(-scores, kind='mergesort')
    scores, labels = scores[order], labels[order]
    last_of_tie = np.r_[np.flatnonzero(np.diff(scores)), scores.size - 1]
    tp = np.cumsum(labels)[last_of_tie]
    return tp, (last_of_tie + 1) - tp, scores[last_of_tie]


def pr_curve(labels, scores):
    """Return (precision, recall, thresholds), one point per distinct score, high to low."""
    labels, scores = _check(labels, scores)
    n_pos = labels.sum()
    if n_pos == 0:
        raise ValueError('precision/recall need at least one positive label')
    tp, fp, thresholds = _counts_by_threshold(labels, scores)
    return tp / (tp + fp), tp / n_pos, thresholds


def roc_curve(labels, scores):
    """Return (false positive rate, true positive rate), starting at (0, 0)."""
    labels, scores = _check(labels, scores)
    n_pos, n_neg = labels.sum(), (~labels).sum()
    if n_pos == 0 or n_neg == 0:
        raise ValueError('AUROC needs both positive and negative labels')
    tp, fp, _ = _counts_by_threshold(labels, scores)
    return np.r_[0.0, fp / n_neg], np.r_[0.0, tp / n_pos]


def auroc(labels, scores):
    """Return the area under the ROC curve (trapezoidal, ties as one step)."""
    fpr, tpr = roc_curve(labels, scores)
    return float(np.sum(np.diff(fpr) * (tpr[1:] + tpr[:-1]) / 2))


def average_precision(labels, scores):
    """Return AP = sum over operating points of (recall step) * precision, as scikit-learn."""
    precision, recall, _ = pr_curve(labels, scores)
    return float(np.sum(np.diff(np.r_[0.0, recall]) * precision))


def _reaches(recall, recall_level):
    """Return which operating points' recall reaches `recall_level`."""
    if not 0.0 < recall_level <= 1.0:
        raise ValueError(f'recall level must be in (0, 1], got {recall_level}')
    # A float tolerance so that recall 0.7 is reached by 7 of 10 positives.
    return recall >= recall_level - 1e-12


def precision_at_recall(labels, scores, recall_level):
    """Return the interpolated Pr@recall: the best precision at any recall >= `recall_level`."""
    precision, recall, _ = pr_curve(labels, scores)
    return float(precision[_reaches(recall, recall_level)].max())


def precision_at_recall_threshold(labels, scores, recall_level):
    """Return the paper's Pr@recall: the precision at the highest threshold reaching the recall."""
    precision, recall, _ = pr_curve(labels, scores)
    # Recall never falls as the threshold drops, and the lowest threshold has recall 1.
    return float(precision[np.argmax(_reaches(recall, recall_level))])


def expected_calibration_error(labels, scores, n_bins=10):
    """Return ECE: bin-size-weighted |accuracy - confidence| over equal-width risk bins."""
    labels, scores = _check(labels, scores)
    if np.any((scores < 0) | (scores > 1)):
        raise ValueError('ECE needs probabilities in [0, 1]')
    bins = np.minimum((scores * n_bins).astype(int), n_bins - 1)
    ece = 0.0
    for b in np.unique(bins):
        in_bin = bins == b
        ece += in_bin.mean() * abs(labels[in_bin].mean() - scores[in_bin].mean())
    return float(ece)


def reliability_bins(labels, scores, n_bins=10):
    """Return (mean risk, observed collision rate, count) per equal-width bin (NaN if empty)."""
    labels, scores = _check(labels, scores)
    bins = np.minimum((scores * n_bins).astype(int), n_bins - 1)
    count = np.bincount(bins, minlength=n_bins)
    with np.errstate(invalid='ignore', divide='ignore'):
        mean_risk = np.bincount(bins, scores, n_bins) / count
        rate = np.bincount(bins, labels.astype(float), n_bins) / count
    return mean_risk, rate, count


def recall_at_false_alarm_rate(labels, scores, fpr_level=0.05):
    """Return the best recall among operating points with false positive rate <= `fpr_level`."""
    fpr, tpr = roc_curve(labels, scores)
    return float(tpr[fpr <= fpr_level + 1e-12].max())


def f1_threshold(labels, scores):
    """Return the score threshold that maximises F1 (risk >= threshold means alarm)."""
    precision, recall, thresholds = pr_curve(labels, scores)
    with np.errstate(invalid='ignore', divide='ignore'):
        f1 = np.nan_to_num(2 * precision * recall / (precision + recall))
    return float(thresholds[int(np.argmax(f1))])


def classification_report(labels, scores):
    """Return the paper's metrics as a dict of floats (fractions, not percent).

    'pr30' .. 'pr100' are the paper's Pr@recall (at the highest threshold reaching the recall),
    'pr30_interp' .. 'pr70_interp' the interpolated one. Both readings agree at recall 1 (the
    highest threshold with full recall has the fewest false positives), so there is no
    'pr100_interp'. AUROC, AP, Pr@recall and 'recall_at_fpr5' need both classes.
    """
    labels, scores = _check(labels, scores)
    report = {
        'frames': int(labels.size),
        'positives': int(labels.sum()),
        'positive_rate': float(labels.mean()),
        'ece': expected_calibration_error(labels, scores),
        'ece15': expected_calibration_error(labels, scores, n_bins=15),
    }
    if 0 < labels.sum() < labels.size:
        report['auroc'] = auroc(labels, scores)
        report['ap'] = average_precision(labels, scores)
        for level in RECALL_LEVELS:
            key = f'pr{round(level * 100)}'
            report[key] = precision_at_recall_threshold(labels, scores, level)
            if level < 1.0:
                report[f'{key}_interp'] = precision_at_recall(labels, scores, level)
        report['recall_at_fpr5'] = recall_at_false_alarm_rate(labels, scores, 0.05)
    return report
