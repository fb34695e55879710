"""Token bags from closed-loop runs, in parallel over worker processes, deterministic under a seed.

Run k of a (split, set) drives scene k mod (number of scenes of that split and set) with a seed
derived from (seed, split, set, k), so the bag is the same whatever the number of workers.
Frames are 0.5 s apart (the planner's 2 Hz) and runs are separated by a 10 s gap, so the
gap-based sequence split of riskmonitor_ros.dataset keeps every run whole.
"""
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
import functools
import json
import multiprocessing
import time
import zlib

import numpy as np
import torch
from tqdm import tqdm

from riskmonitor_ros import bag, planner_tap
from riskmonitor_bench.sim import scenarios
from riskmonitor_bench.sim.controller import ControllerConfig
from riskmonitor_bench.sim.episode import run_episode
from riskmonitor_bench.sim.perception import PerceptionConfig
from riskmonitor_bench.sim.planner import bf16_round, load_planner
from riskmonitor_bench.sim.policies import RiskMonitorPolicy

PLANNER_NAME = 'riskmonitor-sim-planner'
START_NS = 1_700_000_000 * 10**9
RUN_GAP_NS = 10 * 10**9
META_RUNS = 'riskmonitor.runs'
META_PLANNER_CONFIG = 'riskmonitor.planner_config'
_worker = {}
# Workers are forked from a fork server that has imported this module (torch, the planner), the
# simulator (highway-env) and the module torch imports at the planner's first attention call
# (sympy, 1 s) once: a spawned worker imports them anew at every pool, which the evaluation
# creates for every bag and closed-loop set. The server is a clean process (no torch threads
# started), which this one, forked directly, would not be.
_CONTEXT = multiprocessing.get_context('forkserver')
_CONTEXT.set_forkserver_preload([__name__, 'riskmonitor_bench.sim.world',
                                 'torch.fx.experimental.symbolic_shapes'])


def run_specs(split, set_name, n_runs, seed):
    """Return [(run index, scene name, run seed)] of n_runs runs of a split's scenario set."""
    scenes = scenarios.select(split, scenarios.set_kinds(set_name))
    if not scenes:
        raise ValueError(f'no {set_name} scenes in split {split}')
    tag = zlib.crc32(f'{split}/{set_name}'.encode())
    return [(k, scenes[k % len(scenes)].name,
             int(np.random.SeedSequence([seed, tag, k]).generate_state(1)[0]))
            for k in range(n_runs)]


def scene_run_specs(split, runs_per_scene, seed, tag=''):
    """Return [(run index, scene name, run seed)] of runs_per_scene {scene name: runs}, in order.

    Seeds derive from (seed, split, scene, tag, k), so a scene's k-th run is the same whatever
    the other scenes' counts; a different `tag` gives independent runs (preliminary runs).
    """
    specs = []
    for name, n_runs in runs_per_scene.items():
        if scenarios.scene(name).split != split:
            raise ValueError(f'scene {name} is not in split {split}')
        key = zlib.crc32(f'{split}/{name}/{tag}'.encode())
        seeds = [np.random.SeedSequence([seed, key, k]).generate_state(1)[0]
                 for k in range(int(n_runs))]
        specs += [(len(specs) + k, name, int(s)) for k, s in enumerate(seeds)]
    return specs


def frame_tensors(out, loss, loss_steps):
    """Return {topic: array} of one frame's planner outputs and its collision loss (per step)."""
    # The layout a live planner publishes through riskmonitor_ros.planner_tap, bf16-rounded
    # tokens (the bags' storage), and the labels.
    tensors = planner_tap.frame_tensors(
        bf16_round(out.plan_token), bf16_round(out.motion_tokens), **planner_tap.explicit_outputs(
            out.plan_waypoints, out.trajectories, out.mode_scores, out.agent_boxes))
    tensors[bag.COLLISION_LOSS_TOPIC] = np.array([[loss]], np.float32)
    tensors[bag.COLLISION_LOSS_STEPS_TOPIC] = np.asarray(loss_steps, np.float32).reshape(
        1, out.plan_waypoints.shape[0])
    return tensors


def _init(planner_path, perception, controller, brake_checkpoint=None, threshold=None):
    torch.set_num_threads(1)  # one core per worker; also makes results thread-count free
    _worker['model'] = load_planner(planner_path)[0]
    _worker['perception'] = PerceptionConfig(**perception)
    _worker['controller'] = ControllerConfig(**controller)
    if brake_checkpoint:
        # The node's brake policy (engage, hold, hysteresis) on the checkpoint's risk.
        _worker['brake'] = RiskMonitorPolicy(brake_checkpoint, threshold)
    else:
        _worker['brake'] = None


def _run(spec):
    index, name, seed = spec
    scene = scenarios.scene(name)
    run = run_episode(scene, seed, _worker['model'], brake_source=_worker['brake'],
                      perception_cfg=_worker['perception'], controller_cfg=_worker['controller'])
    frames = [frame_tensors(o, float(loss), steps) for o, loss, steps
              in zip(run.outputs, run.collision_loss, run.collision_loss_steps)]
    meta = {'run': index, 'scenario_type': scene.kind, 'scene': name, 'seed': seed,
            'frames': len(frames), 'collided': run.collided,
            'collision_time_s': run.collision_time_s, 'impact_speed': run.impact_speed,
            'collision_frames': int((run.collision_loss > 0).sum()),
            'offroad_frames': run.offroad_frames, 'brake_frames': int(sum(run.braked))}
    return meta, frames


def imap_runs(specs, planner_path, workers, perception=None, controller=None,
              brake_checkpoint=None, threshold=None):
    """Yield (run metadata, frame tensors) per spec, in spec order, from `workers` processes.

    With brake_checkpoint, a RiskMonitor checkpoint brakes the ego when its risk reaches
    `threshold` (default: the checkpoint's).
    """
    args = (str(planner_path), (perception or PerceptionConfig()).to_dict(),
            (controller or ControllerConfig()).to_dict(),
            None if brake_checkpoint is None else str(brake_checkpoint), threshold)
    yield from imap_pool(_run, specs, workers, _init, args)


def imap_pool(fn, items, workers, initializer, initargs):
    """Yield fn(item) for every item, in order, from `workers` worker processes (a number, or a
    riskmonitor_ros.cluster.RayCluster, whose tasks run the same calls).

    Each process runs initializer(*initargs) first; with workers <= 1 this process does, and
    its torch thread count is restored afterwards (initializers set one thread per worker).
    An error of fn or of the initializer is raised here; a worker that dies (killed, crashed,
    or stopped while it started) raises BrokenProcessPool instead of hanging.
    """
    if not isinstance(workers, int):  # a cluster.RayCluster: the same calls, as Ray tasks
        yield from workers.imap(fn, items, initializer, initargs)
        return
    if workers <= 1:
        previous = torch.get_num_threads()
        initializer(*initargs)
        try:
            yield from map(fn, items)
        finally:
            torch.set_num_threads(previous)
        return
    # Not multiprocessing.Pool: it replaces a dead worker and waits for ever for the task the
    # worker held, and replaces for ever a worker that dies while it starts (before any
    # initializer: in spawn's preparation, e.g. re-running a script's unguarded top level, or
    # unpickling the initializer's arguments). The executor notices a dead worker and fails.
    pool = ProcessPoolExecutor(workers, _CONTEXT, initializer=_guarded_init,
                               initargs=(initializer, *initargs))
    finished = False
    try:
        yield from pool.map(functools.partial(_guarded_call, fn), items)
        finished = True
    except BrokenProcessPool as err:
        raise BrokenProcessPool(_BROKEN) from err
    finally:
        if not finished:  # an error or the caller stopped early: stop the workers now
            _terminate(pool)
        pool.shutdown(wait=True, cancel_futures=True)


_BROKEN = ('a worker process of the pool died: killed (out of memory?), crashed, or it failed '
           'while it started (a script that starts the pool runs again in every worker: '
           "guard its top level with `if __name__ == '__main__':`); the worker's own error, "
           'if it had one, is printed above')


def _terminate(pool):
    # Python 3.14 has ProcessPoolExecutor.terminate_workers; before it, its process table.
    terminate = getattr(pool, 'terminate_workers', None)
    if terminate is not None:
        terminate()
        return
    for process in list((getattr(pool, '_processes', None) or {}).values()):
        if process.is_alive():
            process.terminate()


_init_errors = []  # a worker's initializer error, raised again by its first task


def _guarded_init(initializer, *initargs):
    # An initializer that raises breaks the executor with BrokenProcessPool, its error only in
    # the worker's log. Keep the worker alive instead and fail its tasks with the error itself.
    try:
        initializer(*initargs)
    except Exception as err:  # noqa: B902 (any error: re-raised by the task below)
        _init_errors.append(err)


def _guarded_call(fn, item):
    if _init_errors:
        raise _init_errors[0]
    return fn(item)


def _bag_identity(split, set_name, seed):
    return {'riskmonitor.split': split, 'riskmonitor.set': set_name,
            'riskmonitor.seed': str(seed)}


def generate_bag(path, split, set_name, n_runs, planner_path, seed=0, workers=2,
                 overwrite=False, progress=True, perception=None, controller=None, reuse=False):
    """Write a token bag of n_runs closed-loop runs; return a summary dict.

    reuse: keep a bag already at `path` that holds exactly these runs (existing_bag_summary)
    instead of running them again; its summary then says 'reused': True.
    """
    if reuse:
        summary = existing_bag_summary(path, split, set_name, n_runs, planner_path, seed,
                                       perception, controller)
        if summary is not None:
            return {**summary, 'reused': True}
    return write_runs_bag(path, run_specs(split, set_name, n_runs, seed), planner_path,
                          _bag_identity(split, set_name, seed), workers, overwrite, progress,
                          perception, controller, desc=f'{split}_{set_name}')


def existing_bag_summary(path, split, set_name, n_runs, planner_path, seed=0, perception=None,
                         controller=None):
    """Return the summary of the bag at path if generate_bag would write the same runs, else None.

    The same runs: the same split, set and seed, the same planner weights, perception and
    controller settings, and the same (scene, seed) of every run, in order. A bag that is not
    there, unreadable or different gives None.
    """
    try:
        custom = bag.read_info(path).custom_data
    except (OSError, bag.BagError):
        return None
    if any(custom.get(k) != v for k, v in _bag_identity(split, set_name, seed).items()):
        return None
    if custom.get(META_PLANNER_CONFIG) != json.dumps(
            planner_record(planner_path, perception, controller), sort_keys=True):
        return None
    runs = json.loads(custom.get(META_RUNS) or '[]')
    wanted = [(name, run_seed) for _, name, run_seed in run_specs(split, set_name, n_runs, seed)]
    if [(r.get('scene'), r.get('seed')) for r in runs] != wanted:
        return None
    return summarize(runs, 0.0, path)


def planner_record(planner_path, perception=None, controller=None):
    """Return what a bag records of how its runs were made: planner, perception, controller."""
    model, info = load_planner(planner_path)
    return {'name': PLANNER_NAME, 'weights_sha256': info['weights_sha256'],
            'model': model.cfg.to_dict(),
            'perception': (perception or PerceptionConfig()).to_dict(),
            'controller': (controller or ControllerConfig()).to_dict()}


def write_runs_bag(path, specs, planner_path, custom_data=None, workers=2, overwrite=False,
                   progress=True, perception=None, controller=None, desc='runs'):
    """Write a token bag of the closed-loop runs `specs` (no brake); return a summary dict."""
    results = imap_runs(specs, planner_path, workers, perception, controller)
    return write_runs(path, results, planner_path, custom_data, overwrite, progress,
                      perception, controller, len(specs), desc)


def write_runs(path, results, planner_path, custom_data=None, overwrite=False, progress=True,
               perception=None, controller=None, total=None, desc='runs'):
    """Write (run metadata, frame tensors) pairs of imap_runs, in order, as a token bag.

    The planner, perception and controller describe how the runs were made (custom_data).
    Returns a summary dict.
    """
    model, _ = load_planner(planner_path)
    planner_config = planner_record(planner_path, perception, controller)
    runs, stamp = [], START_NS
    start = time.perf_counter()
    writer = bag.BagWriter(path, overwrite=overwrite)
    try:
        for meta, frames in tqdm(results, total=total, desc=desc, unit='run',
                                 disable=not progress):
            meta = dict(meta, start_ns=stamp)
            for tensors in frames:
                writer.write_frame(stamp, tensors)
                stamp += int(model.cfg.step_s * 1e9)
            meta['end_ns'] = stamp - int(model.cfg.step_s * 1e9)
            stamp += RUN_GAP_NS
            runs.append(meta)
        writer.custom_data.update({
            bag.META_PLANNER: PLANNER_NAME, bag.META_D: str(model.cfg.d),
            bag.META_N_MODES: str(model.cfg.n_modes),
            META_PLANNER_CONFIG: json.dumps(planner_config, sort_keys=True),
            META_RUNS: json.dumps(runs), **(custom_data or {})})
    finally:
        writer.close()
    return summarize(runs, time.perf_counter() - start, path)


def summarize(runs, seconds=0.0, path=''):
    """Return frame counts, collision shares and per-type collision rates of a runs table."""
    frames = sum(r['frames'] for r in runs)
    positives = sum(r['collision_frames'] for r in runs)
    by_type = {}
    for r in runs:
        t = by_type.setdefault(r['scenario_type'], dict.fromkeys(
            ('runs', 'collided', 'frames', 'collision_frames', 'brake_frames'), 0))
        t['runs'] += 1
        t['collided'] += int(r['collided'])
        t['frames'] += r['frames']
        t['collision_frames'] += r['collision_frames']
        t['brake_frames'] += r.get('brake_frames', 0)
    for t in by_type.values():
        t['collision_rate'] = t['collided'] / t['runs']
        t['collision_frame_share'] = t['collision_frames'] / max(t['frames'], 1)
    return {'path': str(path), 'runs': len(runs), 'frames': frames,
            'collision_frames': positives, 'collision_frame_share': positives / max(frames, 1),
            'seconds': round(seconds, 1), 'frames_per_s': frames / seconds if seconds else 0.0,
            'by_type': by_type}
