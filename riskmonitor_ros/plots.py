"""PNG plots of scored bags: risk over time, PR and ROC curves, a reliability diagram.

matplotlib's object API (Figure + savefig, Agg), never pyplot: no global state, no display and
no backend switch inside the caller's process. No ROS.
"""
from matplotlib import ticker
from matplotlib.figure import Figure
import numpy as np

from riskmonitor_ros import metrics

RISK_COLOUR, BRAKE_COLOUR, COLLISION_COLOUR = '#1f5fa8', '#f28e2b', '#d62728'
MAX_SEQUENCE_LINES = 40  # per row; beyond this many sequences, boundary lines only clutter
ROW_S = 120.0  # a long bag's risk plot is folded into rows of at least this many seconds
MAX_ROWS = 8


def _save(fig, path):
    fig.savefig(path, dpi=110)
    return path


def _runs(mask, sequence):
    """Return (start, end) index pairs of runs of True that do not cross a sequence boundary."""
    first = np.r_[True, np.diff(sequence) != 0]  # a frame that starts a sequence
    starts = np.flatnonzero(mask & (first | ~np.r_[False, mask[:-1]]))
    ends = np.flatnonzero(mask & (np.r_[first[1:], True] | ~np.r_[mask[1:], False])) + 1
    return list(zip(starts, ends))


def sequence_time_axis(stamp_ns, sequence):
    """Return (time s per frame, sequence start times): sequences back to back, gaps cut out."""
    if stamp_ns.size == 0:
        return np.zeros(0), np.zeros(0)
    starts = np.flatnonzero(np.r_[True, np.diff(sequence) != 0])
    period_s = float(np.median(np.diff(stamp_ns))) * 1e-9 if stamp_ns.size > 1 else 0.1
    period_s = period_s if period_s > 0 else 0.1
    t = np.empty(stamp_ns.size)
    offset = 0.0
    for s, e in zip(starts, np.r_[starts[1:], stamp_ns.size]):
        t[s:e] = offset + (stamp_ns[s:e] - stamp_ns[s]) * 1e-9
        offset = t[e - 1] + period_s  # one frame period between sequences
    return t, t[starts]


def _thresholds(result, settings, fused_threshold):
    """Return (threshold, label) pairs the frames of a result brake at: the tokens', fused."""
    fused = result.fused
    if fused is None or fused_threshold is None or not fused.any():
        return [(settings.threshold, 'threshold')]
    if fused.all():
        return [(fused_threshold, 'fused threshold')]
    return [(settings.threshold, 'token threshold'), (fused_threshold, 'fused threshold')]


def _draw_timeline(ax, result, settings, t, dt, seq_starts, fused_threshold=None):
    """Draw risk, member range, threshold, release level, brakes and collisions on ax."""
    # NaN between sequences breaks the line, so drives are not joined across a cut.
    breaks = np.flatnonzero(np.diff(result.sequence) != 0) + 1
    x = np.insert(t, breaks, np.nan)
    ax.fill_between(x, np.insert(result.member_risk.min(axis=0), breaks, np.nan),
                    np.insert(result.member_risk.max(axis=0), breaks, np.nan),
                    color=RISK_COLOUR, alpha=0.18, linewidth=0, label='member range')
    fused = result.fused is not None and result.fused.any()
    if fused:
        ax.plot(x, np.insert(result.token_risk, breaks, np.nan), color=RISK_COLOUR,
                linewidth=0.7, linestyle='--', label='token risk (ensemble mean)')
    ax.plot(x, np.insert(result.risk, breaks, np.nan), color=RISK_COLOUR, linewidth=1.2,
            label='risk (fused with geometry)' if fused else 'risk (ensemble mean)')
    for threshold, name in _thresholds(result, settings, fused_threshold):
        ax.axhline(threshold, color='#444444', linestyle='--', linewidth=1,
                   label=f'{name} {threshold:.3f}')
        release = threshold * (1.0 - settings.hysteresis)  # brake.BrakePolicy's release level
        if settings.hysteresis > 0:
            ax.axhline(release, color='#888888', linestyle=':', linewidth=1,
                       label=f'release under {release:.3f}')
    spans = [(t[s], t[e - 1] - t[s] + dt) for s, e in _runs(result.brake, result.sequence)]
    ax.broken_barh(spans, (0, 1), facecolors=BRAKE_COLOUR, alpha=0.3, linewidth=0,
                   label='brake')
    if result.labelled:
        hits = [(t[s], t[e - 1] - t[s] + dt) for s, e in _runs(result.labels, result.sequence)]
        ax.broken_barh(hits, (1.02, 0.05), facecolors=COLLISION_COLOUR, linewidth=0,
                       label='collision frame (label)')
    for start in seq_starts[1:]:
        ax.axvline(start - dt / 2, color='#d9d9d9', linewidth=0.6, zorder=0)
    ax.set_ylim(-0.02, 1.1)
    ax.grid(axis='y', color='#eeeeee')
    ax.set_axisbelow(True)


def risk_timeline(result, settings, path, title=None, subtitle='', fused_threshold=None):
    """Plot one bag's risk over time: threshold, release level, brake intervals, collisions.

    A long bag is folded into rows of at least ROW_S seconds each (at most MAX_ROWS rows).
    fused_threshold: the threshold of the frames fused with geometry (result.fused).
    """
    t, seq_starts = sequence_time_axis(result.stamp_ns, result.sequence)
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.1
    end_s = max(t[-1] + dt, dt)
    rows = int(min(MAX_ROWS, max(1, np.ceil(end_s / ROW_S - 1e-9))))
    row_s = end_s / rows
    fig = Figure(figsize=(12, 1.2 + 2.6 * rows if rows > 1 else 4.2), layout='constrained')
    axes = fig.subplots(rows, 1, squeeze=False)[:, 0]
    lines = seq_starts if seq_starts.size <= MAX_SEQUENCE_LINES * rows else seq_starts[:0]
    for row, ax in enumerate(axes):
        _draw_timeline(ax, result, settings, t, dt, lines, fused_threshold)
        ax.set_xlim(row * row_s, (row + 1) * row_s)
        ax.set_ylabel('P(collision)')
    gaps = ', gaps between sequences cut out' if seq_starts.size > 1 else ''
    axes[-1].set_xlabel(f'time (s){gaps}')
    axes[0].set_title(title or str(result.path), loc='left', fontsize=11, fontweight='bold')
    axes[0].set_title(subtitle, loc='right', fontsize=9, color='#555555')
    axes[0].legend(loc='upper left', bbox_to_anchor=(1.005, 1.0), fontsize=9, frameon=False)
    return _save(fig, path)


def _operating_point(labels, risks, threshold):
    """Return (precision, recall, false positive rate) of the alarm risk >= threshold."""
    alarm = risks >= threshold
    tp = int((alarm & labels).sum())
    precision = tp / alarm.sum() if alarm.any() else 1.0
    fpr = (alarm & ~labels).sum() / max(int((~labels).sum()), 1)
    return precision, tp / max(int(labels.sum()), 1), fpr


def pr_curve(curves, threshold, path):
    """Plot precision over recall for each (name, labels, risks) with a positive label."""
    fig = Figure(figsize=(5.6, 5), layout='constrained')
    ax = fig.add_subplot()
    for i, (name, labels, risks) in enumerate(curves):
        precision, recall, _ = metrics.pr_curve(labels, risks)
        ap = metrics.average_precision(labels, risks)
        line, = ax.step(np.r_[0.0, recall], np.r_[precision[0], precision], where='pre',
                        linewidth=2 if i == 0 else 1, label=f'{name}: AP {100 * ap:.1f} %')
        p, r, _ = _operating_point(labels, risks, threshold)
        ax.plot(r, p, 'o', color=line.get_color(), markersize=6)
        if i == 0:
            ax.axhline(labels.mean(), color='#999999', linestyle=':', linewidth=1,
                       label=f'chance ({100 * labels.mean():.1f} % collision frames)')
    ax.plot([], [], 'o', color='#555555', label=f'alarm at threshold {threshold:.3f}')
    ax.set(xlim=(0, 1), ylim=(0, 1.02), xlabel='recall', ylabel='precision',
           title='Precision-recall')
    ax.grid(color='#eeeeee')
    ax.legend(loc='lower left', fontsize=8)
    return _save(fig, path)


def roc_curve(curves, threshold, path):
    """Plot the ROC curve for each (name, labels, risks) with both classes."""
    fig = Figure(figsize=(5.6, 5), layout='constrained')
    ax = fig.add_subplot()
    for i, (name, labels, risks) in enumerate(curves):
        fpr, tpr = metrics.roc_curve(labels, risks)
        auroc = metrics.auroc(labels, risks)
        line, = ax.plot(fpr, tpr, linewidth=2 if i == 0 else 1,
                        label=f'{name}: AUROC {100 * auroc:.1f} %')
        _, r, f = _operating_point(labels, risks, threshold)
        ax.plot(f, r, 'o', color=line.get_color(), markersize=6)
    ax.plot([0, 1], [0, 1], color='#999999', linestyle=':', linewidth=1, label='chance')
    ax.plot([], [], 'o', color='#555555', label=f'alarm at threshold {threshold:.3f}')
    ax.set(xlim=(0, 1), ylim=(0, 1.02), xlabel='false positive rate',
           ylabel='true positive rate (recall)', title='ROC')
    ax.grid(color='#eeeeee')
    ax.legend(loc='lower right', fontsize=8)
    return _save(fig, path)


def reliability_diagram(labels, risks, path, n_bins=10, title='Reliability'):
    """Plot the observed collision rate per risk bin against the diagonal, and bin counts."""
    mean_risk, rate, count = metrics.reliability_bins(labels, risks, n_bins)
    ece = metrics.expected_calibration_error(labels, risks, n_bins)
    centres = (np.arange(n_bins) + 0.5) / n_bins
    fig = Figure(figsize=(5.6, 6), layout='constrained')
    top, bottom = fig.subplots(2, 1, sharex=True, height_ratios=(3, 1))
    filled = count > 0
    top.bar(centres[filled], rate[filled], width=0.9 / n_bins, color=RISK_COLOUR, alpha=0.8,
            label='observed collision rate')
    top.plot(mean_risk[filled], rate[filled], 'o', color='#222222', markersize=4,
             label='at the bin\'s mean risk')
    top.plot([0, 1], [0, 1], color='#999999', linestyle=':', linewidth=1,
             label='perfect calibration')
    top.set(xlim=(0, 1), ylim=(0, 1.02), ylabel='share of collision frames',
            title=f'{title} (ECE {100 * ece:.1f} %, {n_bins} bins)')
    top.grid(color='#eeeeee')
    top.legend(loc='upper left', fontsize=8)
    bottom.bar(centres, count, width=0.9 / n_bins, color='#888888')
    bottom.set_yscale('log')
    bottom.yaxis.set_major_formatter(ticker.FuncFormatter(lambda v, _: f'{v:g}'))
    bottom.yaxis.set_minor_formatter(ticker.NullFormatter())
    bottom.set(ylim=(0.8, max(2, count.max()) * 1.5), xlabel='predicted risk',
               ylabel='frames')
    bottom.grid(axis='y', color='#eeeeee')
    for ax in (top, bottom):
        ax.set_axisbelow(True)
    return _save(fig, path)
