"""Offline scoring in worker processes: each bag cut into parts, one core a part.

One process reading a bag on a thread beside the model thread is held back by the GIL (the
reader is mostly Python) and by the model thread's own speed. Forked workers each read and score
a part of a bag, a range of its MCAP chunks (bag_parts), on one core: the parts' frames are put
back in the bag's order, frames cut by a part's edge are joined and scored here, and the brake
policy runs over the whole bag, so the results equal bag_scoring.score_bag's. A fused monitor's
geometry is read and fused here too, with the brake policy (fused_scoring). A bag that cannot be
cut (several MCAP files, a truncated file, chunks out of time order, a few chunks only) is one
part; a cut that bag_parts.stitch cannot undo exactly makes this process score the bag whole.
"""
import functools
import multiprocessing
from pathlib import Path

import numpy as np
import torch

from riskmonitor_ros import bag, bag_parts, bag_scoring, inference

_WORKER = {}  # the model and the frame counter of a worker process


class _Counter:
    """A progress bar's update() on a counter shared with the parent."""

    def __init__(self, value):
        self._value = value

    def update(self, n):
        with self._value.get_lock():
            self._value.value += n


def _init_worker(model, precision, progress):
    """A worker process's start: one core, the model made ready once (bag_scoring.prepare)."""
    torch.set_num_threads(1)  # one core each: the workers are the parallelism
    _WORKER.update(model=bag_scoring.prepare(model, precision), progress=progress)


def _score_part(path, chunk_range, batch_size, precision, device, allow_truncated):
    """Return (FrameScores, ReadReport, leftovers or None) of a bag or a part of it."""
    leftovers = None if chunk_range is None else []
    frames, report = bag_scoring.score_frames(
        _WORKER['model'], path, batch_size, precision, device, allow_truncated,
        _WORKER['progress'], prefetch=False, chunk_range=chunk_range, leftovers=leftovers)
    return frames, report, leftovers


def _score_task(task):
    return _score_part(*task)


def score_bags(model, paths, settings, batch_size=64, precision='fp32', device='cpu',
               allow_truncated=False, progress=None, workers=1, geometry=None,
               keep_going=False):
    """Score bags with the brake policy; return their BagScores (bag_scoring.score_bag's) in order.

    workers: a number of processes (> 1, CPU only: forked), or a cluster.RayCluster (Ray tasks
    of one CPU each); each bag is cut into that many parts (the cluster's CPU count).
    geometry: fused_scoring.GeometryInputs, or None (see bag_scoring.score_bag).
    keep_going: a bag that fails with one of bag_scoring.BAG_ERRORS gets its error in its place
    in the list, and the other bags still finish; without it the first such error is raised.
    """
    paths = [Path(p) for p in paths]
    kwargs = dict(batch_size=batch_size, precision=precision, device=device, geometry=geometry)
    guard = functools.partial(_guard, keep_going)
    cluster = None if isinstance(workers, int) else workers
    if cluster is None and (workers <= 1 or torch.device(device).type != 'cpu'):
        prepared = bag_scoring.prepare(model, precision)
        return [guard(bag_scoring.score_bag, prepared, p, settings,
                      allow_truncated=allow_truncated, progress=progress, **kwargs)
                for p in paths]
    n_parts = workers if cluster is None else cluster.cpus
    results, tasks = [None] * len(paths), []  # tasks: (bytes, bag index, chunk range or None)
    for i, path in enumerate(paths):
        cut = guard(_parts, path, n_parts)
        if isinstance(cut, Exception):
            results[i] = cut
            continue
        ranges, size = cut
        tasks += [(size / len(ranges), i, r) for r in ranges]
    tasks.sort(key=lambda t: -t[0])  # the largest first
    args = [(paths[i], r, batch_size, precision, device, allow_truncated) for _, i, r in tasks]
    run = _pool_parts if cluster is None else _cluster_parts
    bags_done = _BagsDone(progress, [i for _, i, _ in tasks], len(paths))
    scored = run(model, precision, args, workers, progress, bags_done)
    parts = {(i, _key(r)): part for (_, i, r), part in zip(tasks, scored)}
    prepared = bag_scoring.prepare(model, precision)
    for i, path in enumerate(paths):
        if results[i] is not None:
            continue
        mine = [v for _, v in sorted((k[1], v) for k, v in parts.items() if k[0] == i)]
        error = next((v for v in mine if isinstance(v, Exception)), None)
        if error is not None:
            results[i] = guard(_raise, error)
            continue
        results[i] = guard(_join, prepared, path, mine, settings, kwargs, allow_truncated,
                           progress)
    return results


def _parts(path, n_parts):
    """Return (a bag's chunk ranges (bag_parts.chunk_ranges) or [None]: the bag whole, its
    bytes); a bag that is no bag fails here, naming itself."""
    size = sum(f.stat().st_size for f in bag.read_info(path, True).mcap_paths)
    return bag_parts.chunk_ranges(path, n_parts) or [None], size


def _guard(keep_going, fn, *args, **kwargs):
    """Return fn(*args, **kwargs), or with keep_going the bag's error (BAG_ERRORS) it raised."""
    try:
        return fn(*args, **kwargs)
    except bag_scoring.BAG_ERRORS as err:
        if not keep_going:
            raise
        return err


def _raise(error):
    raise error


class _BagsDone:
    """The bags whose parts have all been scored, as the progress bar's postfix."""

    def __init__(self, progress, bag_of_part, n_bags):
        self._progress, self._bag_of_part = progress, bag_of_part
        self._left = np.bincount(bag_of_part, minlength=n_bags)
        self._done, self._n_bags = n_bags - np.count_nonzero(self._left), n_bags

    def part_done(self, k):
        """Count part k (in task order) as scored."""
        i = self._bag_of_part[k]
        self._left[i] -= 1
        self._done += int(self._left[i] == 0)
        if self._progress is not None and hasattr(self._progress, 'set_postfix_str'):
            self._progress.set_postfix_str(f'{self._done}/{self._n_bags} bags', refresh=False)


def _pool_parts(model, precision, args, workers, progress, bags_done):
    """Return each part's (FrameScores, ReadReport, leftovers) or its bag's error, in order,
    from forked worker processes."""
    context = multiprocessing.get_context('fork')  # the workers inherit the ready model
    counter = context.Value('q', 0)
    prepared = bag_scoring.prepare(model, precision)
    with context.Pool(workers, _init_worker, (prepared, precision, _Counter(counter))) as pool:
        pending = [pool.apply_async(_score_part, a) for a in args]
        shown = 0
        for k, job in enumerate(pending):
            while not job.ready():
                job.wait(0.1)
                shown = _show(progress, counter.value, shown)
            bags_done.part_done(k)
        scored = [_outcome(job.get) for job in pending]
        _show(progress, counter.value, shown)
    return scored


def _cluster_parts(model, precision, args, cluster, progress, bags_done):
    """_pool_parts on a Ray cluster: each worker process gets the trained model once and makes
    it ready there (bag_scoring.prepare)."""
    counter = cluster.counter()
    shown = [0]

    def tick():
        shown[0] = _show(progress, counter.value(), shown[0])

    scored = []
    for part in cluster.imap(_score_task, args, _init_worker, (model, precision, counter),
                             errors='return', tick=tick):
        bags_done.part_done(len(scored))
        scored.append(part)
    tick()
    for part in scored:
        if isinstance(part, Exception) and not isinstance(part, bag_scoring.BAG_ERRORS):
            raise part  # a fault of this program, not of a bag
    return scored


def _outcome(get):
    """Return get(), or the bag error (BAG_ERRORS) it raised."""
    try:
        return get()
    except bag_scoring.BAG_ERRORS as err:
        return err


def _key(chunk_range):
    return -1 if chunk_range is None else chunk_range.start


def _join(model, path, parts, settings, kwargs, allow_truncated, progress):
    """Return the BagScores of a bag from its parts' results, in part order."""
    if len(parts) == 1 and parts[0][2] is None:  # scored whole
        frames, report, _ = parts[0]
        return bag_scoring.with_brakes(path, frames, report, settings, kwargs['geometry'],
                                       allow_truncated)
    require = bag_scoring.frame_topics(bag.read_info(path))
    stitched = bag_parts.stitch(
        [bag_parts.Part(frames.stamp_ns, leftovers) for frames, _, leftovers in parts], require)
    if stitched is None:  # a cut bag_parts cannot undo exactly: this process reads it whole
        return bag_scoring.score_bag(model, path, settings, allow_truncated=allow_truncated,
                                     **kwargs)
    joined = [frame for inserts in stitched.inserts for _, frame in inserts]
    batches = bag_scoring.batch_frames(path, iter(joined), model.cfg.d, model.cfg.n_modes,
                                       kwargs['batch_size'],
                                       inference.dtype_of(kwargs['precision']))
    scored = bag_scoring.score_batches(model, batches, kwargs['precision'], kwargs['device'],
                                       progress, prefetch=False)
    pieces, k = [], 0
    for (frames, _, _), inserts in zip(parts, stitched.inserts):
        positions = np.array([p for p, _ in inserts], np.int64)
        take = slice(k, k + len(inserts))
        k += len(inserts)
        pieces.append(bag_scoring.FrameScores(
            *(np.insert(getattr(frames, f), positions, getattr(scored, f)[..., take], axis=-1)
              for f in ('stamp_ns', 'n_agents', 'collision_loss', 'risk', 'member_risk',
                        'shift_score', 'horizon_risk'))))
    report = bag.ReadReport(messages=sum(r.messages for _, r, _ in parts),
                            frames=sum(r.frames for _, r, _ in parts) + len(joined))
    bag.count_incomplete(report, stitched.incomplete, set(require))
    return bag_scoring.with_brakes(path, bag_scoring.FrameScores.concatenate(pieces, 0), report,
                                   settings, kwargs['geometry'], allow_truncated)


def _show(progress, value, shown):
    """Move the progress bar to the workers' frame count; return the count shown."""
    if progress is not None and value > shown:
        progress.update(value - shown)
    return max(shown, value)
