"""Closed-loop braking evaluation (the paper's collision avoidance test), in-process.

Every scene of a set runs `runs_per_scene` times with seeded jitter under every brake policy
(`sim.policies`); the seeds are those of `generate.run_specs`, the same for every policy, so
policies are compared on the same jittered situations. Critical scenes get NeuroNCAP's score,
nominal scenes the false-brake rate and the speed lost to braking.
"""
import time

import numpy as np
import torch
from tqdm import tqdm

from riskmonitor_bench.sim import scenarios
from riskmonitor_bench.sim.episode import run_episode
from riskmonitor_bench.sim.generate import imap_pool, run_specs
from riskmonitor_bench.resources import DEFAULT_CHECKPOINT, PLANNER_PATH
from riskmonitor_bench.sim.planner import load_planner
from riskmonitor_bench.sim.policies import make_policy, POLICIES

NCAP_MAX = 5.0  # no collision
NCAP_COLLISION_MAX = 4.0  # a collision scores at most this, less the faster the impact
_worker = {}


def ncap_score(collided, impact_speed, v_ref):
    """Return NeuroNCAP's score: 5 without collision, else 4 * max(0, 1 - v_impact / v_ref).

    v_ref None (a nominal scene) has no score: None.
    """
    if v_ref is None:
        return None
    if not collided:
        return NCAP_MAX
    if v_ref <= 0:
        return 0.0
    return NCAP_COLLISION_MAX * max(0.0, 1.0 - impact_speed / v_ref)


def reference_speed(world):
    """Return v_ref, the closing speed |v_ego - v_actor| (vectors) of the scene's actor, or None.

    Taken at the start of the run, it is the impact speed if nobody acted: the ego's speed for
    a stopped car or obstacle, the sum of both speeds head-on, their vector difference across.
    Nominal scenes have no actor: None.
    """
    if world.actor is None:
        return None
    return float(np.linalg.norm(np.asarray(world.ego.velocity) - world.actor.velocity))


class Probe:
    """Wrap a brake source: note v_ref at the first frame and the policy's time per frame."""

    def __init__(self, policy):
        self.policy, self.v_ref, self.seconds = policy, None, 0.0

    def __call__(self, out, context):
        if context.frame == 0:
            self.v_ref = reference_speed(context.world)
        start = time.perf_counter()
        brake = self.policy(out, context)
        self.seconds += time.perf_counter() - start
        return brake


def run_record(policy, index, run, probe, wall_s):
    """Return the record of one closed-loop run (a RunResult braked through `probe`)."""
    frames = len(run.braked)
    braked = np.asarray(run.braked, dtype=bool)
    needed = run.collision_loss > 0
    return {
        'policy': policy, 'run': index, 'scene': run.scene, 'scenario_type': run.kind,
        'seed': run.seed, 'collided': run.collided, 'collision_time_s': run.collision_time_s,
        'impact_speed': run.impact_speed, 'v_ref': probe.v_ref,
        'ncap_score': ncap_score(run.collided, run.impact_speed, probe.v_ref),
        'frames': frames, 'braked_frames': int(braked.sum()),
        'collision_frames': int(needed.sum()),
        'unneeded_brake_frames': int((braked & ~needed).sum()),
        'mean_speed': float(np.mean([pose[3] for pose in run.ego_poses])),
        'wall_s': wall_s, 'policy_ms_per_frame': 1e3 * probe.seconds / max(frames, 1)}


def _init(planner_path, policies, checkpoint, threshold):
    torch.set_num_threads(1)  # one core per worker, as generate.imap_runs
    _worker['model'] = load_planner(planner_path)[0]
    _worker['policies'] = {name: make_policy(name, checkpoint, threshold) for name in policies}


def _run(spec):
    name, index, scene_name, seed = spec
    scene = scenarios.scene(scene_name)
    policy = _worker['policies'][name]
    policy.reset()
    probe = Probe(policy)
    start = time.perf_counter()
    run = run_episode(scene, seed, _worker['model'], brake_source=probe)
    record = run_record(name, index, run, probe, time.perf_counter() - start)
    if name == 'riskmonitor':
        record.update(threshold=policy.threshold, risks=list(policy.risks),
                      brakes=list(policy.brakes))
    return record


def run_closed_loop(split, set_name, runs_per_scene, policies=POLICIES, checkpoint=None,
                    threshold=None, planner_path=None, seed=0, workers=2, progress=True):
    """Run every scene of a split's set `runs_per_scene` times under every policy.

    Returns one record per (policy, run), run-major in run_specs order. checkpoint and
    planner_path default to the bundled ones; threshold None is the checkpoint's.
    """
    unknown = set(policies) - set(POLICIES)
    if unknown:
        raise ValueError(f'unknown policies {sorted(unknown)}; policies: {POLICIES}')
    n_scenes = len(scenarios.select(split, scenarios.set_kinds(set_name)))
    runs = run_specs(split, set_name, runs_per_scene * n_scenes, seed)
    specs = [(name, index, scene, run_seed) for index, scene, run_seed in runs
             for name in policies]
    args = (str(planner_path or PLANNER_PATH), tuple(policies),
            str(checkpoint or DEFAULT_CHECKPOINT), threshold)
    bar = dict(total=len(specs), desc=f'{split}_{set_name} closed loop', unit='run',
               disable=not progress)
    return list(tqdm(imap_pool(_run, specs, workers, _init, args), **bar))


def _mean(values):
    values = [v for v in values if v is not None]
    return float(np.mean(values)) if values else None


def summarize_closed_loop(records):
    """Return collision rate and NCAP score per type and policy, false brakes and speed loss.

    "average" is the mean over the critical types present (nominal scenes have no NCAP score
    and are reported on their own). false_brake_rate (frames braked while the frame's label is
    0, over all frames) and speed_loss (the planner alone's mean speed minus the policy's on
    the same seeds, m/s; runs end at a collision) come from the nominal records.
    """
    policies = [p for p in POLICIES if any(r['policy'] == p for r in records)]
    policies += sorted({r['policy'] for r in records} - set(policies))
    kinds = [k for k in scenarios.KINDS if any(r['scenario_type'] == k for r in records)]
    table, counts = {}, {}
    for kind in kinds:
        for policy in policies:
            rs = [r for r in records if r['scenario_type'] == kind and r['policy'] == policy]
            if rs:
                table.setdefault(kind, {})[policy] = {
                    'collision_rate': float(np.mean([r['collided'] for r in rs])),
                    'ncap_score': _mean(r['ncap_score'] for r in rs)}
                counts.setdefault(kind, {})[policy] = len(rs)
    critical = [k for k in kinds if k in scenarios.CRITICAL_KINDS]
    if critical:
        table['average'] = {
            policy: {metric: _mean(table[k][policy][metric] for k in critical
                                   if policy in table[k])
                     for metric in ('collision_rate', 'ncap_score')}
            for policy in policies}
    nominal = [r for r in records if r['scenario_type'] == 'nominal']
    false_brake, speed_loss = {}, {}
    alone = {(r['scene'], r['seed']): r['mean_speed'] for r in nominal
             if r['policy'] == 'planner'}
    for policy in policies:
        rs = [r for r in nominal if r['policy'] == policy]
        if not rs:
            continue
        frames = sum(r['frames'] for r in rs)
        false_brake[policy] = sum(r['unneeded_brake_frames'] for r in rs) / max(frames, 1)
        paired = [alone[r['scene'], r['seed']] - r['mean_speed'] for r in rs
                  if (r['scene'], r['seed']) in alone]
        if paired:
            speed_loss[policy] = float(np.mean(paired))
    return {'closed_loop': table, 'false_brake_rate': false_brake, 'speed_loss': speed_loss,
            'runs': counts}
