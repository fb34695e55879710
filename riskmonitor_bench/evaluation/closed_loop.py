"""Closed-loop braking evaluation (the paper's collision avoidance test), in-process.

Every scene of a set runs `runs_per_scene` times with seeded jitter under every row, a
PolicySpec: a planner variant (the planner, or U-opt, sim/uopt.py) and a brake score with its
threshold, decided by one brake rule for all (sim/policies.py: the node's brake policy with
the caller's BrakeSettings, or frame by frame). The seeds are those of `generate.run_specs`,
the same for every row, so rows are compared on the same jittered situations. Critical scenes
get NeuroNCAP's score, nominal scenes the false-brake rate and the speed lost to braking.
"""
from dataclasses import dataclass
import time

import numpy as np
import torch
from tqdm import tqdm

from riskmonitor_ros.brake import BrakeSettings
from riskmonitor_bench.evaluation import baselines
from riskmonitor_bench.sim import policies, scenarios
from riskmonitor_bench.sim.episode import run_episode
from riskmonitor_bench.sim.perception import PerceptionConfig, perception_profile
from riskmonitor_bench.sim.generate import imap_pool, run_specs
from riskmonitor_bench.resources import DEFAULT_CHECKPOINT, DEFAULT_PERCEPTION, DEFAULT_PLANNER
from riskmonitor_bench.sim.planner import load_planner
from riskmonitor_bench.sim.uopt import PlanOptimizer, UoptSettings

# Brake scores: none (no brake), the learned monitors (a checkpoint each), the prediction-driven
# baselines (evaluation.baselines; rbd_all: RBD with every mode an agent), the 0 / 1 rules.
SCORES = ('none', 'riskmonitor', 'lpfcn', 'rbd', 'rbd_all', 'gmm', 'corridor', 'oracle')
LEARNED = ('riskmonitor', 'lpfcn')
INDICATORS = ('corridor', 'oracle')
PLANNERS = ('planner', 'uopt')
# The rows a name alone stands for (run_closed_loop's checkpoint and threshold fill them in).
POLICIES = ('planner', 'corridor', 'riskmonitor', 'oracle')
NCAP_MAX = 5.0  # no collision
NCAP_COLLISION_MAX = 4.0  # a collision scores at most this, less the faster the impact
_worker = {}


@dataclass(frozen=True)
class PolicySpec:
    """One closed-loop row: a planner variant and a brake score at a threshold (picklable).

    score: one of SCORES. threshold: the score's brake threshold (the caller's choice, e.g.
    max F1 on val); None is the checkpoint's for the learned scores and INDICATOR_THRESHOLD for
    the 0 / 1 ones; RBD's and GMM's must be given (RBD's, a loss, may exceed 1). checkpoint:
    the learned scores' file. sigma0: GMM's fitted sigma0 (m^2). planner: 'planner' or 'uopt'
    (the plan optimised by sim/uopt.py, tracked by the controller; the monitor reads the
    planner's tokens either way). per_frame: decide on each frame's score alone instead of
    through the brake policy. horizon_s: a learned score's risk of a collision within this
    time-to-collision horizon of its checkpoint instead of the whole plan's (the node's
    `brake_horizon_s`). name: the row's name; '' gives e.g. 'planner', 'uopt', 'riskmonitor',
    'uopt+riskmonitor', 'gmm[per_frame]', 'riskmonitor@1s'.
    """

    score: str = 'none'
    threshold: float | None = None
    checkpoint: str | None = None
    sigma0: float | None = None
    planner: str = 'planner'
    per_frame: bool = False
    horizon_s: float | None = None
    name: str = ''

    def __post_init__(self):
        if self.score not in SCORES:
            raise ValueError(f'unknown score {self.score!r}; scores: {", ".join(SCORES)}')
        if self.planner not in PLANNERS:
            raise ValueError(f'unknown planner {self.planner!r}; planners: {PLANNERS}')
        if self.score == 'none' and (self.threshold is not None or self.per_frame):
            raise ValueError('score none never brakes: it takes no threshold and no per_frame')
        if (self.score in LEARNED) != (self.checkpoint is not None):
            raise ValueError(f'a checkpoint goes with the learned scores {LEARNED} only; '
                             f'score {self.score!r}, checkpoint {self.checkpoint!r}')
        if self.horizon_s is not None and self.score not in LEARNED:
            raise ValueError(f'horizon_s goes with the learned scores {LEARNED} only; score '
                             f'{self.score!r}')
        if (self.score == 'gmm') != (self.sigma0 is not None):
            raise ValueError(f'sigma0 goes with score gmm only; score {self.score!r}, '
                             f'sigma0 {self.sigma0!r}')
        if self.score in ('rbd', 'rbd_all', 'gmm') and self.threshold is None:
            raise ValueError(f'score {self.score!r} needs a threshold (choose it on val)')
        if self.threshold is not None and not 0.0 <= self.threshold < float('inf'):
            raise ValueError(f'threshold must be finite and >= 0, got {self.threshold}')
        if self.checkpoint is not None:
            object.__setattr__(self, 'checkpoint', str(self.checkpoint))
        if self.score in INDICATORS and self.threshold is None:
            object.__setattr__(self, 'threshold', policies.INDICATOR_THRESHOLD)
        if not self.name:
            object.__setattr__(self, 'name', self.default_name())

    def default_name(self):
        """Return the row's name from its planner, score and decision."""
        if self.score == 'none':
            return self.planner
        base = (self.score + ('' if self.horizon_s is None else f'@{self.horizon_s:g}s')
                + ('[per_frame]' if self.per_frame else ''))
        return base if self.planner == 'planner' else f'{self.planner}+{base}'


class BaselineScore:
    """A fitted prediction-driven baseline (evaluation.baselines) as a per-frame score."""

    def __init__(self, method):
        self.method = method

    def reset(self):
        """Nothing to forget: the baselines score each frame alone."""

    def __call__(self, out, context=None):
        return float(self.method.score(baselines.one_frame(out))[0])


def make_score(spec):
    """Return a new score of a PolicySpec (not 'none')."""
    if spec.score in LEARNED:
        return policies.TokenRisk(spec.checkpoint, kind=spec.score, horizon_s=spec.horizon_s)
    if spec.score == 'rbd':
        return BaselineScore(baselines.RBD())
    if spec.score == 'rbd_all':
        return BaselineScore(baselines.RBD(mode='all'))
    if spec.score == 'gmm':
        return BaselineScore(baselines.GMM(sigma0=spec.sigma0))
    if spec.score == 'corridor':
        return policies.CorridorScore()
    if spec.score == 'oracle':
        return policies.OracleScore()
    raise ValueError(f'score {spec.score!r} has no score function')


def make_brake(spec, brake_settings=None, scores=None):
    """Return the brake source of a PolicySpec: NoBrake, or its score through ScoreBrake.

    brake_settings (default BrakeSettings()) are the same for every row; `scores`, a dict,
    shares one score object between rows of the same score (one checkpoint load per worker).
    """
    if spec.score == 'none':
        return policies.NoBrake()
    scores = {} if scores is None else scores
    key = (spec.score, spec.checkpoint, spec.sigma0, spec.horizon_s)
    if key not in scores:
        scores[key] = make_score(spec)
    score = scores[key]
    threshold = spec.threshold
    if threshold is None:  # a learned score: the checkpoint's
        threshold = score.scorer.record.threshold
    return policies.ScoreBrake(score, threshold, brake_settings or BrakeSettings(),
                               spec.per_frame)


def as_spec(policy, checkpoint=None, threshold=None):
    """Return a PolicySpec as it is, or the one a name of POLICIES stands for.

    'riskmonitor' takes `checkpoint` (default the bundled one) and `threshold` (None: the
    checkpoint's).
    """
    if isinstance(policy, PolicySpec):
        return policy
    if policy not in POLICIES:
        raise ValueError(f'unknown policy {policy!r}: give a PolicySpec or one of {POLICIES}')
    if policy == 'planner':
        return PolicySpec()
    if policy == 'riskmonitor':
        return PolicySpec('riskmonitor', threshold, str(checkpoint or DEFAULT_CHECKPOINT))
    return PolicySpec(policy)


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


def row_fields(spec, brake, optimizer=None):
    """Return the record fields that say how a row planned and braked in one run.

    planner, score, decision ('brake_policy', 'per_frame' or None for no brake), threshold,
    brake_settings (the BrakeSettings as a dict with the row's threshold; None per frame or
    without a brake), checkpoint, sigma0; with a score, its `risks` and `brakes` per frame;
    uopt_settings (None on the planner) and on U-opt rows the per-frame uopt_initial_loss and
    uopt_final_loss (the collision term against the planner's own predictions) and
    uopt_ms_per_frame.
    """
    scored = spec.score != 'none'
    fields = {'planner': spec.planner, 'score': spec.score,
              'decision': ('per_frame' if spec.per_frame else 'brake_policy') if scored else None,
              'threshold': brake.threshold,
              'brake_settings': brake.settings_record() if scored else None,
              'checkpoint': spec.checkpoint, 'sigma0': spec.sigma0, 'horizon_s': spec.horizon_s,
              'uopt_settings': None}
    if scored:
        fields.update(risks=list(brake.risks), brakes=list(brake.brakes))
    if optimizer is not None:
        fields.update(uopt_settings=optimizer.settings.to_dict(),
                      uopt_initial_loss=[i['initial_loss'] for i in optimizer.infos],
                      uopt_final_loss=[i['final_loss'] for i in optimizer.infos],
                      uopt_ms_per_frame=1e3 * float(np.mean(optimizer.seconds))
                      if optimizer.seconds else 0.0)
    return fields


def _init(planner_path, specs, brake_settings, uopt_settings, perception):
    torch.set_num_threads(1)  # one core per worker, as generate.imap_runs
    _worker['model'] = load_planner(planner_path)[0]
    _worker['perception'] = PerceptionConfig(**perception)
    _worker['specs'] = specs
    scores = {}  # one score object per kind, checkpoint and sigma0, shared between rows
    _worker['brakes'] = [make_brake(spec, brake_settings, scores) for spec in specs]
    _worker['optimizer'] = PlanOptimizer(uopt_settings)


def _run(task):
    row, index, scene_name, seed = task
    spec, brake = _worker['specs'][row], _worker['brakes'][row]
    optimizer = _worker['optimizer'] if spec.planner == 'uopt' else None
    brake.reset()
    if optimizer is not None:
        optimizer.reset()
    probe = Probe(brake)
    start = time.perf_counter()
    run = run_episode(scenarios.scene(scene_name), seed, _worker['model'], brake_source=probe,
                      plan_optimizer=optimizer, perception_cfg=_worker['perception'])
    record = run_record(spec.name, index, run, probe, time.perf_counter() - start)
    record.update(row_fields(spec, brake, optimizer))
    return record


def run_closed_loop(split, set_name, runs_per_scene, policies=POLICIES, checkpoint=None,
                    threshold=None, planner_path=None, seed=0, workers=2, progress=True,
                    brake_settings=None, uopt=None, scenes=None, perception=None):
    """Run every scene of a split's set `runs_per_scene` times under every row of `policies`.

    policies: PolicySpecs, or names of POLICIES, which `checkpoint` (default the bundled one)
    and `threshold` (None: the checkpoint's) fill in (as_spec). brake_settings (default
    BrakeSettings(), the node's) are every row's brake policy, each row at its own threshold;
    uopt (default UoptSettings()) optimises every 'uopt' row's plans. `scenes` (names) keeps
    only those scenes' runs, with the seeds they have in the whole set; perception is the
    PerceptionConfig of every run. planner_path and perception default to the world of the
    bundled checkpoint (resources.DEFAULT_PLANNER, DEFAULT_PERCEPTION). Returns one record per
    (row, run), run-major in run_specs order; run_record's and row_fields' fields.
    """
    specs = tuple(as_spec(p, checkpoint, threshold) for p in policies)
    names = [spec.name for spec in specs]
    if len(set(names)) < len(names):
        raise ValueError(f'row names must differ, got {names}')
    n_scenes = len(scenarios.select(split, scenarios.set_kinds(set_name)))
    runs = run_specs(split, set_name, runs_per_scene * n_scenes, seed)
    if scenes is not None:
        unknown = set(scenes) - {name for _, name, _ in runs}
        if unknown:
            raise ValueError(f'scenes {sorted(unknown)} are not in {split} {set_name}')
        runs = [run for run in runs if run[1] in scenes]
    tasks = [(row, index, scene, run_seed) for index, scene, run_seed in runs
             for row in range(len(specs))]
    perception = perception or perception_profile(DEFAULT_PERCEPTION)
    args = (str(planner_path or DEFAULT_PLANNER), specs, brake_settings or BrakeSettings(),
            uopt or UoptSettings(), perception.to_dict())
    bar = dict(total=len(tasks), desc=f'{split}_{set_name} closed loop', unit='run',
               disable=not progress)
    return list(tqdm(imap_pool(_run, tasks, workers, _init, args), **bar))


def _mean(values):
    values = [v for v in values if v is not None]
    return float(np.mean(values)) if values else None


def summarize_closed_loop(records):
    """Return collision rate and NCAP score per type and policy, false brakes and speed loss.

    Rows (policies) come in the order of the records. "average" is the mean over the critical
    types present (nominal scenes have no NCAP score and are reported on their own).
    false_brake_rate (frames braked while the frame's label is 0, over all frames) and
    speed_loss (the 'planner' row's mean speed minus the row's on the same seeds, m/s; runs end
    at a collision) come from the nominal records.
    """
    rows = list(dict.fromkeys(r['policy'] for r in records))  # in the records' order
    kinds = [k for k in scenarios.KINDS if any(r['scenario_type'] == k for r in records)]
    table, counts = {}, {}
    for kind in kinds:
        for policy in rows:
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
            for policy in rows}
    nominal = [r for r in records if r['scenario_type'] == 'nominal']
    false_brake, speed_loss = {}, {}
    alone = {(r['scene'], r['seed']): r['mean_speed'] for r in nominal
             if r['policy'] == 'planner'}
    for policy in rows:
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
