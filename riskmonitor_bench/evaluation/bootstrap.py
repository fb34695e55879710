"""Bootstrap confidence intervals that resample whole scenes, not frames.

Frames of one scene (and of one run) are strongly correlated, so resampling frames would make
the intervals far too narrow. A replicate draws scenes with replacement and, with `runs`, then
draws runs with replacement inside every drawn scene (a two-stage bootstrap: the test scenes
are few, and the runs within a scene vary too). With `strata` (the scenario type of every
frame) scenes are drawn within each stratum, which keeps its number of scenes: a replicate has
the test set's mix of scenario types. Percentile intervals.

`paired_difference` compares two methods scored on the same frames: both are evaluated on the
identical replicate, so the scene-to-scene variation they share cancels in the difference.
"""
import numpy as np

from riskmonitor_ros import metrics


def _members(keys):
    """Return (unique keys, list of index arrays per key)."""
    unique, inverse = np.unique(np.asarray(keys), return_inverse=True)
    order = np.argsort(inverse, kind='stable')
    bounds = np.r_[0, np.cumsum(np.bincount(inverse, minlength=unique.size))]
    return unique, [order[bounds[k]:bounds[k + 1]] for k in range(unique.size)]


def _layout(groups, runs=None, strata=None):
    """Return per stratum (one without strata), per scene, its frame index, per run with runs."""
    groups = np.asarray(groups)
    scenes, frames = _members(groups)
    members = frames
    if runs is not None:
        runs = np.asarray(runs)
        if runs.shape != groups.shape:
            raise ValueError(f'runs must have one entry per frame ({groups.size}), '
                             f'got {runs.shape}')
        members = [[index[r] for r in _members(runs[index])[1]] for index in frames]
    if strata is None:
        return [members]
    strata = np.asarray(strata)
    if strata.shape != groups.shape:
        raise ValueError(f'strata must have one entry per frame ({groups.size}), '
                         f'got {strata.shape}')
    scene_strata = []
    for scene, index in zip(scenes, frames):
        values = np.unique(strata[index])
        if values.size != 1:
            raise ValueError(f'scene {scene} lies in more than one stratum: {values.tolist()}')
        scene_strata.append(values[0])
    return [[members[s] for s in in_stratum] for in_stratum in _members(scene_strata)[1]]


def _draw(layout, rng, two_stage):
    """Return one replicate's frame index: scenes per stratum, then runs within drawn scenes."""
    picked = [scenes[s] for scenes in layout for s in rng.integers(0, len(scenes), len(scenes))]
    if not two_stage:
        return np.concatenate(picked)
    return np.concatenate([scene[r] for scene in picked
                           for r in rng.integers(0, len(scene), len(scene))])


def resample_index(groups, rng, runs=None, strata=None):
    """Return the frame index of one replicate: scenes (and runs within them) with replacement."""
    return _draw(_layout(groups, runs, strata), rng, runs is not None)


def _defined(value):
    return value is not None and bool(np.isfinite(value))


def bootstrap(statistic, n_frames, groups, n_boot=1000, seed=0, runs=None, level=0.95,
              strata=None):
    """Return {name: (low, high)} percentile intervals of statistic(index) -> {name: value}.

    A replicate for which a statistic is undefined (statistic leaves it out or gives None /
    NaN, e.g. AUROC of a replicate with one class) does not count for that statistic; the
    number of replicates used is returned under '_replicates' per name. level 1 gives the
    replicates' (min, max).
    """
    groups = np.asarray(groups)
    if groups.shape != (n_frames,):
        raise ValueError(f'groups must have one entry per frame ({n_frames}), got {groups.shape}')
    if not 0.0 < level <= 1.0:
        raise ValueError(f'level must be in (0, 1], got {level}')
    layout = _layout(groups, runs, strata)
    rng = np.random.default_rng(seed)
    values = {}
    for _ in range(n_boot):
        for name, value in statistic(_draw(layout, rng, runs is not None)).items():
            if _defined(value):
                values.setdefault(name, []).append(float(value))
    tail = (1.0 - level) / 2 * 100
    intervals = {name: tuple(np.percentile(v, [tail, 100 - tail]).tolist())
                 for name, v in values.items()}
    intervals['_replicates'] = {name: len(v) for name, v in values.items()}
    return intervals


def ranking_statistics(labels, scores):
    """Return AUROC, AP and recall at 5 % false alarms ({} if the labels have one class)."""
    labels = np.asarray(labels, dtype=bool)
    if labels.all() or not labels.any():
        return {}
    return {'auroc': metrics.auroc(labels, scores),
            'ap': metrics.average_precision(labels, scores),
            'recall_at_fpr5': metrics.recall_at_false_alarm_rate(labels, scores, 0.05)}


def paired_difference(statistic, scores_a, scores_b, labels, groups, strata, n_boot=1000,
                      seed=0, runs=None, level=0.95):
    """Return {name: {difference, interval, replicates, excludes_zero}} of method A minus B.

    statistic(labels, scores) -> {name: value}, e.g. `ranking_statistics`. Every replicate
    draws scenes within each stratum of `strata` (None: one stratum), runs within scenes with
    `runs`, and evaluates both methods on that identical index. 'difference' is the one on all
    frames, 'interval' the percentile interval (None if no replicate defined it), 'replicates'
    the number of replicates it is defined on. Names undefined on all frames are left out.
    """
    labels = np.asarray(labels)
    scores_a, scores_b = np.asarray(scores_a), np.asarray(scores_b)
    if not labels.shape == scores_a.shape == scores_b.shape == (labels.size,):
        raise ValueError(f'labels {labels.shape}, scores_a {scores_a.shape} and scores_b '
                         f'{scores_b.shape} must be one entry per frame')

    def difference(index):
        a = statistic(labels[index], scores_a[index])
        b = statistic(labels[index], scores_b[index])
        return {name: a[name] - b[name] for name in a
                if _defined(a[name]) and _defined(b.get(name))}

    point = difference(np.arange(labels.size))
    intervals = bootstrap(difference, labels.size, groups, n_boot, seed, runs, level, strata)
    replicates = intervals.pop('_replicates')
    out = {}
    for name, value in point.items():
        interval = intervals.get(name)
        out[name] = {'difference': float(value), 'interval': interval,
                     'replicates': replicates.get(name, 0),
                     'excludes_zero': interval is not None and (interval[0] > 0
                                                                or interval[1] < 0)}
    return out
