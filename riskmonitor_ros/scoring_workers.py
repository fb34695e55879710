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


def _init_worker(model, counter):
    torch.set_num_threads(1)  # one core each: the workers are the parallelism
    _WORKER.update(model=model, progress=_Counter(counter))


def _score_part(path, chunk_range, batch_size, precision, device, allow_truncated):
    """Return (FrameScores, ReadReport, leftovers or None) of a bag or a part of it."""
    leftovers = None if chunk_range is None else []
    frames, report = bag_scoring.score_frames(
        _WORKER['model'], path, batch_size, precision, device, allow_truncated,
        _WORKER['progress'], prefetch=False, chunk_range=chunk_range, leftovers=leftovers)
    return frames, report, leftovers


def score_bags(model, paths, settings, batch_size=64, precision='fp32', device='cpu',
               allow_truncated=False, progress=None, workers=1, geometry=None):
    """Score bags with the brake policy; return their BagScores (bag_scoring.score_bag's) in order.

    workers > 1 (CPU only) forks that many processes; each bag is cut into `workers` parts.
    geometry: fused_scoring.GeometryInputs, or None (see bag_scoring.score_bag).
    """
    paths = [Path(p) for p in paths]
    kwargs = dict(batch_size=batch_size, precision=precision, device=device, geometry=geometry)
    if workers <= 1 or torch.device(device).type != 'cpu':
        return [bag_scoring.score_bag(model, p, settings, allow_truncated=allow_truncated,
                                      progress=progress, **kwargs) for p in paths]
    tasks = []  # (bag index, chunk range or None), the largest first
    for i, path in enumerate(paths):
        ranges = bag_parts.chunk_ranges(path, workers) or [None]
        size = sum(f.stat().st_size for f in bag.read_info(path, True).mcap_paths)
        tasks += [(size / len(ranges), i, r) for r in ranges]
    tasks.sort(key=lambda t: -t[0])
    context = multiprocessing.get_context('fork')  # the workers inherit the loaded model
    counter = context.Value('q', 0)
    with context.Pool(workers, _init_worker, (model, counter)) as pool:
        pending = [(i, r, pool.apply_async(_score_part, (paths[i], r, batch_size, precision,
                                                         device, allow_truncated)))
                   for _, i, r in tasks]
        shown = 0
        for *_, job in pending:
            while not job.ready():
                job.wait(0.1)
                shown = _show(progress, counter, shown)
        parts = {(i, _key(r)): job.get() for i, r, job in pending}  # a worker's error rises
        _show(progress, counter, shown)
    results = []
    for i, path in enumerate(paths):
        mine = sorted((k[1], v) for k, v in parts.items() if k[0] == i)
        results.append(_join(model, path, [v for _, v in mine], settings, kwargs,
                             allow_truncated, progress))
    return results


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


def _show(progress, counter, shown):
    """Move the progress bar to the workers' frame count; return the count shown."""
    if progress is not None and counter.value > shown:
        progress.update(counter.value - shown)
    return max(shown, counter.value)
