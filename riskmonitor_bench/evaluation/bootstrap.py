"""Bootstrap confidence intervals that resample whole scenes, not frames.

Frames of one scene (and of one run) are strongly correlated, so resampling frames would make
the intervals far too narrow. A replicate draws scenes with replacement and, with `runs`, then
draws runs with replacement inside every drawn scene (a two-stage bootstrap: the test scenes
are few, and the runs within a scene vary too). Percentile intervals.
"""
import numpy as np


def _members(keys):
    """Return (unique keys, list of index arrays per key)."""
    unique, inverse = np.unique(np.asarray(keys), return_inverse=True)
    order = np.argsort(inverse, kind='stable')
    bounds = np.r_[0, np.cumsum(np.bincount(inverse, minlength=unique.size))]
    return unique, [order[bounds[k]:bounds[k + 1]] for k in range(unique.size)]


def resample_index(groups, rng, runs=None):
    """Return the frame index of one replicate: scenes (and runs within them) with replacement."""
    _, members = _members(groups)
    picked = rng.integers(0, len(members), len(members))
    parts = []
    for g in picked:
        index = members[g]
        if runs is not None:
            _, run_members = _members(np.asarray(runs)[index])
            chosen = rng.integers(0, len(run_members), len(run_members))
            index = np.concatenate([index[run_members[r]] for r in chosen])
        parts.append(index)
    return np.concatenate(parts)


def bootstrap(statistic, n_frames, groups, n_boot=1000, seed=0, runs=None, level=0.95):
    """Return {name: (low, high)} percentile intervals of statistic(index) -> {name: value}.

    A replicate for which a statistic is undefined (statistic leaves it out or gives None /
    NaN, e.g. AUROC of a replicate with one class) does not count for that statistic; the
    number of replicates used is returned under '_replicates' per name.
    """
    groups = np.asarray(groups)
    if groups.shape != (n_frames,):
        raise ValueError(f'groups must have one entry per frame ({n_frames}), got {groups.shape}')
    rng = np.random.default_rng(seed)
    values = {}
    for _ in range(n_boot):
        for name, value in statistic(resample_index(groups, rng, runs)).items():
            if value is not None and np.isfinite(value):
                values.setdefault(name, []).append(float(value))
    tail = (1.0 - level) / 2 * 100
    intervals = {name: tuple(np.percentile(v, [tail, 100 - tail]).tolist())
                 for name, v in values.items()}
    intervals['_replicates'] = {name: len(v) for name, v in values.items()}
    return intervals
