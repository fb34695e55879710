"""`riskmonitor bench paper`: the paper's evaluation on the benchmark world, end to end.

Stages (STAGES), each writing `stages/<name>.json` under the output directory, so that any of
them can be run again on its own once the stages it reads have run (`--stages`):
- data: token bags of the shipped planner on the disjoint train / val / test scenes of
  `sim/scenarios.py`; the critical test set balanced by the appendix's integer program;
- open_loop: RiskMonitor and LP-FCN trained on all train frames (the pooled model the node
  ships), RBD / GMM / MC Dropout fitted on val; both test sets with scene-bootstrap intervals,
  per scenario type, and paired stratified differences RiskMonitor minus each baseline;
  checkpoints of both learned monitors and the baselines' val thresholds for the closed loop;
- per_set: RiskMonitor and LP-FCN trained per set as in the paper (nominal train frames for
  the nominal test set, critical for critical), focal and mixup alpha chosen on that set's val;
- regression: the same RiskMonitor regressing log(1 + collision loss): does classifying win?
- actionable: calibration before / after, the threshold modes, the shift study;
- horizons: the pooled RiskMonitor with time-to-collision horizons (the node's recipe): AUROC
  per horizon on both test sets, and in closed loop braking on a near horizon's risk (graded,
  the node's `brake_horizon_s`) against braking on the whole plan's at the same threshold;
- ablations: ensemble size (with its focal alpha), mixup alpha, decoder layers, inputs;
- learning_curve: nominal test AUROC / AP against the number of nominal training frames;
- closed_loop: every policy a score braking through the node's one brake policy, the same
  settings for all (thresholds max F1 on val), the planner alone and the U-opt analogue as
  bases, a second table deciding frame by frame, one set through real ROS topics;
then the report: results.json (every stage's results merged), report.md and PNG plots.
`quick` runs every stage at a small scale (CI); the figures it gives are not the paper's.
"""
from dataclasses import asdict, dataclass, field, replace
import json
from pathlib import Path
import time
from types import SimpleNamespace

import numpy as np
import torch

from riskmonitor_ros import bag, checkpoint, dataset, metrics, recipe, thresholds, training
from riskmonitor_ros.brake import BrakeSettings
from riskmonitor_ros.inference import inference_model
from riskmonitor_ros.model import ModelConfig
from riskmonitor_bench import resources
from riskmonitor_bench.evaluation import (actionable, baselines, closed_loop, frames, fusion,
                                          report, ros_loop)
from riskmonitor_bench.evaluation.balance import balance_runs
from riskmonitor_bench.evaluation.bootstrap import bootstrap, paired_difference, ranking_statistics
from riskmonitor_bench.evaluation.timing import median_ms
from riskmonitor_bench.sim import generate, pipeline, scenarios
from riskmonitor_bench.sim.perception import perception_profile

STAGES = ('data', 'open_loop', 'per_set', 'regression', 'actionable', 'horizons', 'ablations',
          'learning_curve', 'closed_loop')
TEST_SETS = ('nominal', 'critical')
METRIC_KEYS = ('auroc', 'ap', 'pr30', 'pr50', 'pr70', 'pr100', 'pr30_interp', 'pr50_interp',
               'pr70_interp', 'ece', 'recall_at_fpr5')
TYPE_METRIC_KEYS = ('auroc', 'ap', 'pr30', 'pr50', 'pr70', 'recall_at_fpr5')
# The training bags' run counts are the benchmark world's (pipeline.DATASET_RUNS); the balanced
# critical test set replaces the round-robin one.
DATA_BAGS = (('train', 'nominal'), ('train', 'critical'), ('val', 'nominal'),
             ('val', 'critical'), ('test', 'nominal'))
LEARNED = {'RiskMonitor': 'riskmonitor', 'LP-FCN': 'lpfcn'}  # method -> closed-loop score
FUSED = fusion.Fused.name  # RiskMonitor with the planner's explicit outputs (fusion.py)


@dataclass
class BenchSettings:
    """Sizes of every stage; `full()` is the documented run, `quick()` the CI one."""

    scale: float = 1.0  # times pipeline.DATASET_RUNS
    # Runs per critical test scene to balance from (the paper ran 100 before its ILP); with
    # 20 test scenes and 45 runs each at least, 80 leave the program room to balance.
    pool_runs: int = 80
    min_runs: int = 45  # balanced set: runs per scene at least (the paper's 45)
    max_runs: int = 1200  # balanced set: runs in all at most (the paper's 1200)
    share_low: float = 0.46
    share_high: float = 0.54
    epochs: int = 20
    members: int = 4
    mixup_alpha: float = 1.0  # the paper's best on NeuroNCAP
    # per_set: the grid of (focal alpha, mixup alpha) chosen on each set's val; it holds the
    # paper's choices, 0.75 / 3.0 (nuScenes) and 0.5 / 1.0 (NeuroNCAP).
    per_set_focal_alphas: tuple = (0.5, 0.75)
    per_set_mixup_alphas: tuple = (1.0, 3.0)
    ablation_epochs: int = 20
    # 12 members cost a quarter of the stage (3 h budget) and measured no better than 6.
    ensemble_sizes: tuple = (1, 2, 3, 4, 6)
    mixup_alphas: tuple = (0.0, 1.0, 3.0)
    layers: tuple = (1, 2, 3)
    inputs: tuple = ('plan', 'motion', 'plan+motion')
    mc_dropout_k: int = 10
    n_boot: int = 1000
    # learning_curve: nominal training frames of each point (nested: the first runs of one
    # long sequence of nominal train runs, independent of the train bag's). The top point is
    # 60k frames, 6 x the train bag: the runs of 100k take about 50 min on 2 cores, more than
    # the 3 h budget of the whole run leaves.
    learning_curve_frames: tuple = (10_000, 30_000, 60_000)
    critical_runs_per_scene: int = 10  # closed loop, per critical test scene and policy
    nominal_runs_per_scene: int = 5  # closed loop, per nominal test scene and policy
    ros_runs_per_scene: int = 10  # the set run through ROS (critical test scenes)
    closed_loop_scenes: tuple = ()  # test scenes of the closed loop; () is every one
    seed: int = 0
    workers: int = 2
    # The world: the perception profile of every run (sim.perception.PROFILES) and the planner
    # trained under it ('' is the bundled one of that perception).
    perception: str = 'ideal'
    planner: str = ''

    @classmethod
    def full(cls, **overrides):
        """Return the documented full run's settings."""
        return replace(cls(), **overrides)

    @classmethod
    def quick(cls, **overrides):
        """Return the CI run's settings: every stage, tiny sizes.

        At scale 0.1 the nominal test set's 16 runs include some that collide, so both test
        sets' metrics are computed.
        """
        return replace(cls(scale=0.1, pool_runs=2, min_runs=1, max_runs=60, epochs=2,
                           per_set_focal_alphas=(0.5,), per_set_mixup_alphas=(1.0,),
                           ablation_epochs=2, ensemble_sizes=(1, 4), mixup_alphas=(0.0,),
                           layers=(1,), inputs=('plan',), mc_dropout_k=3, n_boot=50,
                           learning_curve_frames=(150, 300),
                           critical_runs_per_scene=1, nominal_runs_per_scene=1,
                           ros_runs_per_scene=1,
                           closed_loop_scenes=tuple(scenarios.select('test', kind)[0].name
                                                    for kind in scenarios.KINDS)),
                       **overrides)


@dataclass
class EvalSet:
    """One labelled set: its planner outputs, which carry its tokens (frames.tokens)."""

    name: str
    frames: frames.PlannerFrames

    @property
    def tokens(self):
        """Return the set's TokenDataset."""
        return self.frames.tokens

    def subset(self, index, name=None):
        """Return the frames at `index` as an EvalSet."""
        return EvalSet(name or self.name, self.frames.subset(index))


@dataclass
class Bench:
    """A run of the benchmark: settings, output directory, timings and results so far."""

    out: Path
    settings: BenchSettings
    progress: bool = True
    domain_id: int | None = None  # of the closed loop through ROS
    timing_s: dict = field(default_factory=dict)
    results: dict = field(default_factory=dict)  # stage name -> its results
    cache: dict = field(default_factory=dict)  # loaded sets, trained methods, scores

    @property
    def planner_path(self):
        """Return the planner weights of every run."""
        if self.settings.planner:
            return Path(self.settings.planner)
        return resources.planner_for(self.settings.perception)

    @property
    def perception(self):
        """Return the PerceptionConfig of every run."""
        return perception_profile(self.settings.perception)

    def log(self, text):
        """Print a stage message (always: a long benchmark should say what it is doing)."""
        print(f'[bench paper] {text}', flush=True)

    def stage_path(self, name):
        """Return the file of a stage's results."""
        return self.out / 'stages' / f'{name}.json'

    def stage(self, name):
        """Return a stage's results, from this run or from the file an earlier run wrote."""
        if name not in self.results:
            path = self.stage_path(name)
            if not path.exists():
                raise FileNotFoundError(f'stage {name!r} has not run in {self.out}: run it '
                                        f'first (--stages {name})')
            self.results[name] = json.loads(path.read_text())
        return self.results[name]

    def sets(self):
        """Return (train, val, {test set name: EvalSet}), loaded once from the data stage."""
        if 'sets' not in self.cache:
            self.stage('data')
            train = load_set(self, 'train', [_bag_path(self, 'train', k) for k in TEST_SETS])
            val = load_set(self, 'val', [_bag_path(self, 'val', k) for k in TEST_SETS])
            tests = {k: load_set(self, k, [_bag_path(self, 'test', k)]) for k in TEST_SETS}
            self.cache['sets'] = (train, val, tests)
        return self.cache['sets']


# ----------------------------------------------------------------------------- 1. data

def _bag_path(bench, split, set_name):
    return bench.out / 'data' / f'{split}_{set_name}'


def balanced_critical_test(bench):
    """Run a pool of runs per critical test scene; write the integer program's prefix of each."""
    s = bench.settings
    names = [sc.name for sc in scenarios.select('test', scenarios.CRITICAL_KINDS)]
    specs = generate.scene_run_specs('test', {n: s.pool_runs for n in names}, s.seed)
    pool = {n: [] for n in names}
    results = generate.imap_runs(specs, bench.planner_path, s.workers, bench.perception)
    for meta, frames_ in _bar(bench, results, len(specs), 'critical test pool runs'):
        pool[meta['scene']].append((meta, frames_))
    solution = balance_runs([[m['frames'] for m, _ in pool[n]] for n in names],
                            [[m['collision_frames'] for m, _ in pool[n]] for n in names],
                            s.min_runs, s.share_low, s.share_high, s.max_runs)
    counts = dict(zip(names, solution.runs.tolist()))
    chosen = [run for n in names for run in pool[n][:counts[n]]]
    summary = generate.write_runs(
        _bag_path(bench, 'test', 'critical'), chosen, bench.planner_path,
        {'riskmonitor.split': 'test', 'riskmonitor.set': 'critical',
         'riskmonitor.seed': str(s.seed), 'riskmonitor.balance': json.dumps(counts)},
        overwrite=True, progress=False, perception=bench.perception)
    pool_stats = {n: {'runs': len(pool[n]), 'frames': sum(m['frames'] for m, _ in pool[n]),
                      'collision_frames': sum(m['collision_frames'] for m, _ in pool[n])}
                  for n in names}
    return {'pool': pool_stats, 'balance': solution.to_dict(names),
            'bag': _bag_summary(summary)}


def _bag_summary(summary):
    keep = ('runs', 'frames', 'collision_frames', 'collision_frame_share', 'by_type')
    return {k: summary[k] for k in keep}


def make_data(bench):
    """Generate every bag of the benchmark (deterministic under the seed)."""
    s = bench.settings
    figures = {}
    for split, set_name in DATA_BAGS:
        runs = max(1, int(round(pipeline.DATASET_RUNS[split, set_name] * s.scale)))
        summary = generate.generate_bag(_bag_path(bench, split, set_name), split, set_name,
                                        runs, bench.planner_path, s.seed, s.workers,
                                        overwrite=True, progress=bench.progress,
                                        perception=bench.perception)
        figures[f'{split}_{set_name}'] = _bag_summary(summary)
    figures['test_critical'] = balanced_critical_test(bench)
    return figures


def load_set(bench, name, bags):
    """Return the EvalSet of some bags, checking that tokens and planner outputs line up."""
    tokens = dataset.load_dataset([str(b) for b in bags], bf16=True)
    outputs = frames.load_planner_frames([str(b) for b in bags])
    if not np.array_equal(tokens.stamp_ns, outputs.stamp_ns):
        raise RuntimeError(f'{name}: token and planner-output frames differ')
    return EvalSet(name, replace(outputs, tokens=tokens))


# ----------------------------------------------------------------------------- 2. open loop

class EnsembleMethod:
    """A trained RiskMonitor or LP-FCN ensemble behind the baselines' scoring interface.

    It reads the tokens that PlannerFrames carry (frames.tokens).
    """

    is_probability = True

    def __init__(self, name, model, threshold=0.5, fitted=None):
        self.name, self.model, self.threshold = name, model, threshold
        self.fitted = fitted  # the recipe's Fitted: calibration, thresholds, shift statistics
        # Folded once, as the node does at start-up: method_costs times scoring, not folding.
        self.scoring_model = inference_model(model, 'fp32')

    def fit(self, val):
        """Choose the brake threshold: max F1 on validation (the recipe did, if it fitted)."""
        if self.fitted is None:
            self.threshold = thresholds.max_f1_threshold(val.labels, self.score(val))

    def score(self, frames_):
        """Return the ensemble risk of every frame."""
        if frames_.tokens is None:
            raise ValueError(f'{self.name} reads tokens: load the frames with their tokens')
        return training.score_folded(self.scoring_model, frames_.tokens)[0].astype(np.float64)


def train_method(name, train_set, val_set, settings, cfg_overrides=None, train_overrides=None,
                 horizon_steps=()):
    """Train an ensemble on all train frames with the training recipe, its threshold on val.

    horizon_steps: () is the paper's model, without time-to-collision horizons (they share its
    trunk); None the recipe's default horizons (the node's checkpoint). Returns
    (EnsembleMethod, train log).
    """
    train = training.TrainSettings(**{'epochs': settings.epochs,
                                      'mixup_alpha': settings.mixup_alpha,
                                      'seed': settings.seed, **(train_overrides or {})})
    recipe_ = recipe.Recipe(ensemble=settings.members, settings=train, horizon_steps=horizon_steps,
                            **(cfg_overrides or {}))
    fitted = recipe.fit(train_set.tokens, np.arange(len(train_set.tokens)), val_set.tokens,
                        np.arange(len(val_set.tokens)), recipe_, progress=False)
    return (EnsembleMethod(name, fitted.model, fitted.threshold, fitted),
            {'config': fitted.model.cfg.to_dict(), 'settings': train.to_dict(),
             'focal_alpha': fitted.log['focal_alpha'],
             'final_loss': fitted.log['epochs'][-1]['loss']})


def report_metrics(labels, scores, is_probability):
    """Return the table's metrics (fractions); ECE only for probabilities."""
    report_ = metrics.classification_report(labels, np.clip(scores, 0, 1) if is_probability
                                            else (scores - scores.min())
                                            / max(np.ptp(scores), 1e-12))
    out = {k: report_.get(k) for k in METRIC_KEYS}
    if not is_probability:
        out['ece'] = None
    return out


def evaluate(labels, scores, eval_set, is_probability, n_boot, seed):
    """Return the metrics with 95 % scene-bootstrap intervals under 'ci'."""
    labels = np.asarray(labels, dtype=bool)
    point = report_metrics(labels, scores, is_probability)
    ci = bootstrap(lambda index: report_metrics(labels[index], scores[index], is_probability),
                   labels.size, eval_set.frames.scene, n_boot, seed,
                   runs=eval_set.frames.sequence, strata=eval_set.frames.scenario_type)
    replicates = ci.pop('_replicates')
    return {**point, 'ci': {k: ci.get(k) for k in METRIC_KEYS if point[k] is not None},
            'bootstrap_replicates': replicates}


def by_type(labels, scores, eval_set, is_probability):
    """Return {scenario type: metrics} of one method's scores on a test set."""
    out = {}
    kinds = eval_set.frames.scenario_type
    for kind in dict.fromkeys(kinds.tolist()):
        mask = kinds == kind
        y = np.asarray(labels, dtype=bool)[mask]
        row = {'frames': int(mask.sum()), 'positives': int(y.sum())}
        if 0 < y.sum() < y.size:
            m = report_metrics(y, scores[mask], is_probability)
            row.update({k: m[k] for k in TYPE_METRIC_KEYS})
        else:
            row.update(dict.fromkeys(TYPE_METRIC_KEYS))
        out[kind] = row
    return out


def paired(labels, scores_a, scores_b, eval_set, n_boot, seed):
    """Return the paired stratified bootstrap of method A minus B (AUROC, AP, R@5%FA)."""
    f = eval_set.frames
    return paired_difference(ranking_statistics, scores_a, scores_b, labels, f.scene,
                             f.scenario_type, n_boot, seed, runs=f.sequence)


def save_method_checkpoint(path, method, settings, log):
    """Write a learned method's checkpoint (calibration, thresholds, shift) for the closed loop."""
    checkpoint.save_checkpoint(path, method.model, method.threshold,
                               {'bench': 'paper', 'settings': asdict(settings), **log,
                                'calibration': method.model.calibration.to_dict(),
                                'thresholds': method.fitted.thresholds},
                               shift=method.fitted.shift)


def load_method(name, path):
    """Return the EnsembleMethod of a checkpoint written by save_method_checkpoint."""
    model, record = checkpoint.load_checkpoint(path)
    fitted = SimpleNamespace(thresholds=record.info.get('thresholds', {}), shift=record.shift)
    return EnsembleMethod(name, model, record.threshold, fitted)


def open_loop(bench):
    """Train the learned monitors, fit the baselines, score both test sets; save them."""
    s = bench.settings
    train_set, val_set, test_sets = bench.sets()
    methods, logs = {}, {}
    for name in LEARNED:
        bench.log(f'training {name} ({s.members} members, {s.epochs} epochs)')
        cfg = {} if name == 'RiskMonitor' else {'model': 'lpfcn'}
        methods[name], logs[name] = train_method(name, train_set, val_set, s, cfg)
        save_method_checkpoint(_checkpoint_path(bench, name), methods[name], s, logs[name])
    methods['RBD'] = baselines.RBD()  # the top-scored mode of each agent, as a planner's loss
    methods['RBD (all modes)'] = baselines.RBD(mode='all')  # every mode an agent of its own
    methods['GMM'] = baselines.GMM()
    methods['MC Dropout'] = baselines.MCDropout(  # the plan head of this world's planner
        bench.planner_path, k=s.mc_dropout_k, seed=s.seed)
    # Last: it stacks the monitor and the geometric baselines, fitted before it on val.
    methods[FUSED] = fusion.Fused(methods['RiskMonitor'], methods['RBD (all modes)'],
                                  methods['RBD'], methods['GMM'])
    results, types, scores, val_thresholds = {}, {}, {}, {}
    for name, method in methods.items():
        bench.log(f'{name}: fit on validation, score the test sets')
        method.fit(val_set.frames)
        if name in LEARNED:
            val_thresholds[name] = float(method.threshold)
        else:  # the brake threshold of the closed loop: max F1 on val, as the monitors'
            val_scores = np.asarray(method.score(val_set.frames), dtype=np.float64)
            val_thresholds[name] = float(thresholds.max_f1_threshold(val_set.frames.labels,
                                                                     val_scores))
        for eval_set in test_sets.values():
            risk = np.asarray(method.score(eval_set.frames), dtype=np.float64)
            scores[eval_set.name, name] = risk
            labels = eval_set.frames.labels
            results.setdefault(eval_set.name, {})[name] = evaluate(
                labels, risk, eval_set, method.is_probability, s.n_boot, s.seed)
            for kind, row in by_type(labels, risk, eval_set, method.is_probability).items():
                types.setdefault(eval_set.name, {}).setdefault(kind, {})[name] = row
    differences, fused_differences = {}, {}
    for eval_set in test_sets.values():
        for ours, table in (('RiskMonitor', differences), (FUSED, fused_differences)):
            for name in methods:
                if name not in (ours, FUSED):
                    table.setdefault(eval_set.name, {})[name] = paired(
                        eval_set.frames.labels, scores[eval_set.name, ours],
                        scores[eval_set.name, name], eval_set, s.n_boot, s.seed)
    bench.cache['methods'], bench.cache['scores'] = methods, scores
    _save_scores(bench, scores)
    extras = {'training': logs, 'thresholds': {n: methods[n].threshold for n in logs},
              'val_thresholds': val_thresholds,
              'gmm_sigma0': getattr(methods['GMM'], 'sigma0', None),
              'fusion': methods[FUSED].describe(),
              'cost': method_costs(methods, test_sets['critical'])}
    return {'open_loop': results, 'open_loop_by_type': types, 'paired': differences,
            'paired_fused': fused_differences, 'open_loop_extras': extras}


def _checkpoint_path(bench, name):
    return bench.out / 'checkpoints' / f'{LEARNED[name]}.safetensors'


def _save_scores(bench, scores):
    path = bench.out / 'scores.npz'
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(path, **{f'{k[0]}::{k[1]}': v for k, v in scores.items()})


def load_scores(bench):
    """Return {(test set, method): scores} of the open-loop stage (this run's or its file)."""
    if 'scores' not in bench.cache:
        bench.stage('open_loop')
        with np.load(bench.out / 'scores.npz') as z:
            bench.cache['scores'] = {tuple(k.split('::', 1)): z[k] for k in z.files}
    return bench.cache['scores']


def learned_methods(bench):
    """Return {name: EnsembleMethod} of the open-loop stage's learned monitors."""
    methods = bench.cache.get('methods')
    if methods is None:
        bench.stage('open_loop')
        methods = {name: load_method(name, _checkpoint_path(bench, name)) for name in LEARNED}
        bench.cache['methods'] = methods
    return {name: methods[name] for name in LEARNED}


def method_costs(methods, eval_set):
    """Return each method's cost per frame (ms) on a frame with the set's most agents."""
    i = int(np.argmax(eval_set.frames.n_agents()))
    one = eval_set.frames.subset([i])
    costs = {name: median_ms(lambda m=m: m.score(one)) for name, m in methods.items()}
    n_agents = int(one.n_agents()[0])
    mc = methods.get('MC Dropout')
    if mc is not None:
        # What MC Dropout costs a planner that cannot be cut open after its plan token.
        full = mc.cost_per_frame_ms(n_agents=max(n_agents, 1))
        costs[f'MC Dropout, {mc.k} full planner passes'] = full['full_planner_ms']
        costs[f'MC Dropout, {mc.k} full planner passes batched'] = full['full_planner_batched_ms']
    return {'n_agents': n_agents, 'ms_per_frame': costs}


# ----------------------------------------------------------------------------- 3. per set

def kinds_index(eval_set, set_name):
    """Return the positions of a set's frames whose scenario type belongs to `set_name`."""
    kinds = scenarios.set_kinds(set_name)
    return np.flatnonzero(np.isin(eval_set.frames.scenario_type, kinds))


def per_set(bench):
    """Train RiskMonitor and LP-FCN per test set on that set's train frames, as the paper.

    Focal alpha and mixup alpha come from a grid, chosen by AP on that set's val frames.
    """
    s = bench.settings
    train_set, val_set, test_sets = bench.sets()
    pooled = bench.stage('open_loop')['open_loop']
    out = {}
    for set_name, test in test_sets.items():
        train = train_set.subset(kinds_index(train_set, set_name), f'train_{set_name}')
        val = val_set.subset(kinds_index(val_set, set_name), f'val_{set_name}')
        for name in LEARNED:
            cfg = {} if name == 'RiskMonitor' else {'model': 'lpfcn'}
            grid, best = [], None
            for focal in s.per_set_focal_alphas:
                for mix in s.per_set_mixup_alphas:
                    bench.log(f'per set: {name} on {set_name} train frames, focal alpha '
                              f'{focal}, mixup alpha {mix}')
                    method, _ = train_method(name, train, val, s, cfg,
                                             {'focal_alpha': focal, 'mixup_alpha': mix})
                    val_ap = report_metrics(val.frames.labels, method.score(val.frames),
                                            True)['ap']
                    grid.append({'focal_alpha': focal, 'mixup_alpha': mix, 'val_ap': val_ap})
                    if best is None or (val_ap or 0.0) > best[0]:
                        best = (val_ap or 0.0, focal, mix, method)
            _, focal, mix, method = best
            risk = method.score(test.frames)
            out.setdefault(set_name, {})[name] = {
                'metrics': evaluate(test.frames.labels, risk, test, True, s.n_boot, s.seed),
                'focal_alpha': focal, 'mixup_alpha': mix, 'grid': grid,
                'train_frames': len(train.frames)}
        out[set_name]['RiskMonitor (pooled, shipped)'] = {
            'metrics': pooled[set_name]['RiskMonitor'], 'train_frames': len(train_set.frames)}
    return {'per_set': out}


# ----------------------------------------------------------------------------- 4. regression

def regression(bench):
    """Train the pooled RiskMonitor to regress log(1 + loss); compare it with classifying."""
    s = bench.settings
    train_set, _, test_sets = bench.sets()
    classified = learned_methods(bench)['RiskMonitor']
    bench.log('regression: RiskMonitor regressing log(1 + collision loss)')
    train = training.TrainSettings(epochs=s.epochs, mixup_alpha=s.mixup_alpha, seed=s.seed,
                                   objective='regression')
    cfg = recipe.Recipe(ensemble=s.members, horizon_steps=()).config(train_set.tokens,
                                                                     s.members)
    model, _ = training.train_ensemble(train_set.tokens, np.arange(len(train_set.tokens)), cfg,
                                       train, progress=False)
    out = {}
    for set_name, test in test_sets.items():
        labels = test.frames.labels
        predicted = training.score_regression(model, test.tokens)[0].astype(np.float64)
        risk = classified.score(test.frames)
        out[set_name] = {
            'classification': evaluate(labels, risk, test, True, s.n_boot, s.seed),
            'regression': evaluate(labels, predicted, test, False, s.n_boot, s.seed),
            'paired': paired(labels, risk, predicted, test, s.n_boot, s.seed)}
    return {'regression': out}


# ----------------------------------------------------------------------------- 5. actionable

def actionable_stage(bench):
    """Calibration before and after, the threshold modes, the shift study (actionable.py)."""
    train_set, val_set, test_sets = bench.sets()
    learned = learned_methods(bench)
    scores = load_scores(bench)
    monitor = learned['RiskMonitor']
    bench.log('calibration, threshold modes')
    result = {
        'calibration': actionable.calibration_table(learned, test_sets, bench.out / 'plots'),
        'calibration_maps': {name: m.model.calibration.to_dict() for name, m in learned.items()},
        'threshold_modes': actionable.threshold_modes(
            monitor.fitted.thresholds, {name: scores[name, 'RiskMonitor'] for name in test_sets},
            test_sets),
    }
    bench.log(f'shift: RiskMonitor trained without {actionable.HELD_OUT_KIND} scenes')
    result['shift'] = actionable.shift_study(train_method, train_set, val_set, test_sets,
                                             monitor, bench.settings)
    return {'actionable': result}


# ----------------------------------------------------------------------------- 6. horizons

HORIZON_CHECKPOINT = 'riskmonitor_horizons.safetensors'


def horizons_stage(bench):
    """Time-to-collision horizons: open loop per horizon, graded braking in closed loop."""
    s = bench.settings
    train_set, val_set, test_sets = bench.sets()
    bench.log('horizons: RiskMonitor with the recipe\'s time-to-collision horizons')
    method, log = train_method('RiskMonitor (horizons)', train_set, val_set, s,
                               horizon_steps=None)
    path = bench.out / 'checkpoints' / HORIZON_CHECKPOINT
    save_method_checkpoint(path, method, s, log)
    horizons_s = tuple(method.model.cfg.horizon_s)
    open_loop_ = {}
    for set_name, test in test_sets.items():
        every = np.arange(len(test.tokens))
        open_loop_[set_name] = {
            'risk': report_metrics(test.frames.labels, method.score(test.frames), True),
            'horizons': recipe.horizon_report(method.model, test.tokens, every)}
    # Rows: the planner alone (the speed-loss base), braking on the whole plan's risk, and
    # braking on each shorter horizon's, all at the checkpoint's threshold (as the node).
    spec = closed_loop.PolicySpec
    rows = [spec('none'), spec('riskmonitor', method.threshold, str(path))]
    rows += [spec('riskmonitor', method.threshold, str(path), horizon_s=h)
             for h in horizons_s[:-1]]
    records = []
    for set_name, runs in (('critical', s.critical_runs_per_scene),
                           ('nominal', s.nominal_runs_per_scene)):
        bench.log(f'horizons: {set_name} test scenes in closed loop, {len(rows)} rows')
        records += closed_loop.run_closed_loop(
            'test', set_name, runs, rows, planner_path=bench.planner_path, seed=s.seed,
            workers=s.workers, progress=bench.progress, brake_settings=BrakeSettings(),
            scenes=_scenes_of(s, set_name), perception=bench.perception)
    summary = closed_loop.summarize_closed_loop(records)
    return {'horizons': {
        'horizons_s': list(horizons_s), 'threshold': method.threshold,
        'focal_alpha': log['focal_alpha'], 'open_loop': open_loop_,
        'closed_loop': summary['closed_loop'], 'false_brake_rate': summary['false_brake_rate'],
        'speed_loss': summary['speed_loss'], 'runs': summary['runs']}}


# ----------------------------------------------------------------------------- 7. ablations

def ablations(bench):
    """Retrain one factor at a time; return {factor: {value: {set: {auroc, ap}}}}."""
    s = bench.settings
    train_set, val_set, test_sets = bench.sets()
    reference = learned_methods(bench)['RiskMonitor']
    variants = [('ensemble_size', n, {'ensemble': n}, {}) for n in s.ensemble_sizes]
    variants += [('mixup_alpha', a, {}, {'mixup_alpha': a}) for a in s.mixup_alphas]
    variants += [('decoder_layers', n, {'layers': n}, {}) for n in s.layers]
    variants += [('inputs', x, {'inputs': x}, {}) for x in s.inputs]
    base = ModelConfig()
    defaults = {'ensemble_size': s.members, 'mixup_alpha': s.mixup_alpha,
                'decoder_layers': base.n_layers, 'inputs': base.inputs}
    out = {}
    for factor, value, cfg, train in _bar(bench, variants, len(variants), 'ablations'):
        if value == defaults[factor] and s.ablation_epochs == s.epochs:
            method, log = reference, None  # the main RiskMonitor is this variant
        else:
            members = cfg.pop('ensemble', s.members)
            method, log = train_method(f'{factor}={value}', train_set, val_set,
                                       replace(s, epochs=s.ablation_epochs, members=members),
                                       cfg, train)
        row = {}
        for eval_set in test_sets.values():
            risk = method.score(eval_set.frames)
            m = report_metrics(eval_set.frames.labels, risk, True)
            row[eval_set.name] = {'auroc': m['auroc'], 'ap': m['ap']}
        if log is not None:
            row['focal_alpha'] = log['focal_alpha']
        out.setdefault(factor, {})[str(value)] = row
    return {'ablations': out}


# ----------------------------------------------------------------------------- 8. learning curve

def learning_curve_bag(bench, n_frames):
    """Write (or keep) a bag of fresh nominal train runs holding at least n_frames frames."""
    s = bench.settings
    path = bench.out / 'data' / 'learning_curve_nominal'
    if path.exists():
        try:
            if len(dataset.load_dataset([str(path)])) >= n_frames:
                return path
        except bag.BagError as err:  # e.g. an interrupted run's, cut short
            bench.log(f'learning curve: {err}; writing the bag again')
    names = [sc.name for sc in scenarios.select('train', 'nominal')]
    per_frames = 30  # frames of a nominal run (15 s at 2 Hz), less when it ends early
    runs_per_scene = int(np.ceil(1.15 * n_frames / per_frames / len(names)))
    specs = generate.scene_run_specs('train', {n: runs_per_scene for n in names}, s.seed,
                                     tag='learning_curve')
    order = np.random.default_rng(s.seed).permutation(len(specs))  # scenes mixed in the prefix
    specs = [(k, *specs[i][1:]) for k, i in enumerate(order)]
    generate.write_runs_bag(path, specs, bench.planner_path,
                            {'riskmonitor.split': 'train', 'riskmonitor.set': 'nominal',
                             'riskmonitor.seed': str(s.seed),
                             'riskmonitor.purpose': 'learning_curve'},
                            s.workers, overwrite=True, progress=bench.progress,
                            perception=bench.perception,
                            desc='learning-curve runs')
    return path


def learning_curve(bench):
    """Nominal test AUROC / AP of RiskMonitor and LP-FCN against nominal training frames."""
    s = bench.settings
    _, val_set, test_sets = bench.sets()
    test = test_sets['nominal']
    val = val_set.subset(kinds_index(val_set, 'nominal'), 'val_nominal')
    pool = load_set(bench, 'learning_curve', [learning_curve_bag(bench,
                                                                 max(s.learning_curve_frames))])
    try:  # the focal and mixup alpha the per_set stage chose on nominal val, where it ran
        chosen = bench.stage('per_set')['per_set']['nominal']
    except FileNotFoundError:
        chosen = {}
    points = []
    # Whole runs, in bag order, up to n_frames: each point holds the points before it.
    ends = np.flatnonzero(np.diff(pool.frames.sequence, append=-1) != 0) + 1
    for n_frames in s.learning_curve_frames:
        cut = int(ends[np.searchsorted(ends, min(n_frames, ends[-1]))])
        train = pool.subset(np.arange(cut), f'train_nominal_{n_frames}')
        for name in LEARNED:
            cfg = {} if name == 'RiskMonitor' else {'model': 'lpfcn'}
            alphas = {k: chosen[name][k] for k in ('focal_alpha', 'mixup_alpha')
                      if name in chosen and chosen[name].get(k) is not None}
            bench.log(f'learning curve: {name} on {cut} nominal frames')
            method, _ = train_method(name, train, val, s, cfg, alphas)
            m = report_metrics(test.frames.labels, method.score(test.frames), True)
            points.append({'method': name, 'frames': cut,
                           'positives': int(train.frames.labels.sum()),
                           'auroc': m['auroc'], 'ap': m['ap'], **alphas})
    baselines_ = {name: {k: r.get(k) for k in ('auroc', 'ap')}
                  for name, r in bench.stage('open_loop')['open_loop']['nominal'].items()
                  if name not in LEARNED}
    return {'learning_curve': {'points': points, 'baselines': baselines_}}


# ----------------------------------------------------------------------------- 9. closed loop

def closed_loop_specs(bench):
    """Return the closed-loop rows: (brake-policy specs, frame-by-frame specs)."""
    extras = bench.stage('open_loop')['open_loop_extras']
    t = extras['val_thresholds']
    ckpt = {name: str(_checkpoint_path(bench, name)) for name in LEARNED}
    spec = closed_loop.PolicySpec
    rows = [spec('none'), spec('none', planner='uopt'),
            spec('corridor'), spec('oracle'),
            spec('riskmonitor', t['RiskMonitor'], ckpt['RiskMonitor']),
            spec('lpfcn', t['LP-FCN'], ckpt['LP-FCN']),
            spec('rbd', t['RBD']), spec('gmm', t['GMM'], sigma0=extras['gmm_sigma0']),
            spec('riskmonitor', t['RiskMonitor'], ckpt['RiskMonitor'], planner='uopt')]
    try:  # a RiskMonitor row per threshold mode, where the actionable stage has run
        modes = bench.stage('actionable')['actionable']['threshold_modes']
    except FileNotFoundError:
        modes = {}
    for mode, entry in modes.items():
        if mode != 'max_f1' and 'threshold' in entry:
            rows.append(spec('riskmonitor', entry['threshold'], ckpt['RiskMonitor'],
                             name=f'riskmonitor[{mode}]'))
    per_frame = [replace(r, per_frame=True, name='') for r in rows
                 if r.score != 'none' and r.planner == 'planner' and '[' not in r.name]
    return rows, per_frame


def _scenes_of(settings, set_name):
    """Return the closed-loop scenes of a test set, or None for all of them."""
    if not settings.closed_loop_scenes:
        return None
    kinds = scenarios.set_kinds(set_name)
    return [n for n in settings.closed_loop_scenes if scenarios.scene(n).kind in kinds]


def reductions(table, policies, bases=('planner', 'uopt', 'corridor')):
    """Return {policy: {vs_<base>: relative reduction of the average collision rate}}."""
    average = table.get('average', {})
    out = {}
    for policy in policies:
        rate = average.get(policy, {}).get('collision_rate')
        out[policy] = {}
        for base in bases:
            base_rate = average.get(base, {}).get('collision_rate')
            out[policy][f'vs_{base}'] = (None if rate is None or not base_rate
                                         else (base_rate - rate) / base_rate)
    return out


def closed_loop_stage(bench):
    """Every row through one brake policy, the frame-by-frame table, one set through ROS."""
    s = bench.settings
    rows, per_frame = closed_loop_specs(bench)
    settings = BrakeSettings()
    records, frame_records = [], []
    common = dict(planner_path=bench.planner_path, seed=s.seed, workers=s.workers,
                  progress=bench.progress, brake_settings=settings,
                  perception=bench.perception)
    for set_name, runs in (('critical', s.critical_runs_per_scene),
                           ('nominal', s.nominal_runs_per_scene)):
        bench.log(f'closed loop: {set_name} test scenes, {len(rows)} rows through the brake '
                  f'policy, {len(per_frame)} frame by frame')
        common['scenes'] = _scenes_of(s, set_name)
        records += closed_loop.run_closed_loop('test', set_name, runs, rows, **common)
        frame_records += closed_loop.run_closed_loop('test', set_name, runs, per_frame,
                                                     **common)
    summary = closed_loop.summarize_closed_loop(records)
    frame_summary = closed_loop.summarize_closed_loop(frame_records)
    names = list(dict.fromkeys(r['policy'] for r in records))
    monitor = next(r for r in rows if r.score == 'riskmonitor' and r.planner == 'planner')
    bench.log('closed loop through ROS: riskmonitor_node in its own process')
    common['scenes'] = _scenes_of(s, 'critical')
    ros_records = ros_loop.run_ros_closed_loop(
        'test', 'critical', s.ros_runs_per_scene, monitor.checkpoint, monitor.threshold,
        bench.planner_path, s.seed, domain_id=bench.domain_id, progress=bench.progress,
        scenes=common['scenes'], perception=bench.perception)
    inprocess = [r for r in records if r['policy'] == monitor.name
                 and r['scenario_type'] in scenarios.CRITICAL_KINDS]
    if s.ros_runs_per_scene != s.critical_runs_per_scene:
        inprocess = closed_loop.run_closed_loop('test', 'critical', s.ros_runs_per_scene,
                                                (monitor,), **common)
    table = summary['closed_loop']
    return {
        # The paper's table is per critical scenario type; nominal collisions stand apart.
        'closed_loop': {k: v for k, v in table.items() if k != 'nominal'},
        'nominal_closed_loop': table.get('nominal'),
        'closed_loop_per_frame': {k: v for k, v in frame_summary['closed_loop'].items()
                                  if k != 'nominal'},
        'closed_loop_reductions': reductions(table, names),
        'oracle_ceiling': {k: v['oracle']['collision_rate'] for k, v in table.items()
                           if k in scenarios.CRITICAL_KINDS and 'oracle' in v},
        'brake_settings': {k: v for k, v in asdict(settings).items() if k != 'threshold'},
        'closed_loop_thresholds': {r['policy']: r.get('threshold') for r in records},
        'closed_loop_runs': summary.get('runs'),
        'false_brake_rate': summary['false_brake_rate'],
        'false_brake_rate_per_frame': frame_summary['false_brake_rate'],
        'speed_loss': summary.get('speed_loss'),
        'ros_vs_inprocess': {**ros_loop.compare_decisions(ros_records, inprocess),
                             'runs': len(ros_records)},
    }


# ----------------------------------------------------------------------------- the run

STAGE_FUNCTIONS = {'open_loop': open_loop, 'per_set': per_set, 'regression': regression,
                   'actionable': actionable_stage, 'horizons': horizons_stage,
                   'ablations': ablations,
                   'learning_curve': learning_curve, 'closed_loop': closed_loop_stage}


def _bar(bench, iterable, total, desc):
    from tqdm import tqdm

    return tqdm(iterable, total=total, desc=desc, unit='run' if 'run' in desc else 'it',
                disable=not bench.progress, leave=False)


def data_stage(bench, reuse_data=False):
    """Generate the bags (or keep an earlier run's, with reuse_data); return their figures."""
    figures_path = bench.out / 'data' / 'figures.json'
    if reuse_data and figures_path.exists():
        return json.loads(figures_path.read_text())
    figures = make_data(bench)
    dataset.dump_json(figures, figures_path)
    return figures


def run(out_dir, settings, progress=True, reuse_data=False, quick=False, domain_id=None,
        stages=STAGES):
    """Run the stages into out_dir; return every stage's results merged (also results.json).

    Stages not in `stages` are read from the files an earlier run wrote, where they exist.
    """
    unknown = [name for name in stages if name not in STAGES]
    if unknown:
        raise ValueError(f'unknown stages {unknown}; stages: {", ".join(STAGES)}')
    bench = Bench(Path(out_dir), settings, progress, domain_id=domain_id)
    (bench.out / 'stages').mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    threads = torch.get_num_threads()
    torch.set_num_threads(max(1, settings.workers))
    try:
        for name in (n for n in STAGES if n in stages):
            bench.log(f'stage {name}')
            stage_start = time.perf_counter()
            if name == 'data':
                result = {'data': data_stage(bench, reuse_data)}
            else:
                result = STAGE_FUNCTIONS[name](bench)
            bench.timing_s[name] = round(time.perf_counter() - stage_start, 1)
            bench.log(f'stage {name} done in {bench.timing_s[name]:.0f} s')
            result['timing_s'] = bench.timing_s[name]
            bench.results[name] = result
            dataset.dump_json(result, bench.stage_path(name))
    finally:
        torch.set_num_threads(threads)
    results = {'settings': asdict(settings), 'quick': bool(quick), 'stages_run': list(stages),
               'timing_s': {}}
    for name in STAGES:
        path = bench.stage_path(name)
        if name not in bench.results and path.exists():
            bench.results[name] = json.loads(path.read_text())
        stage_results = bench.results.get(name)
        if stage_results is not None:
            results['timing_s'][name] = stage_results.get('timing_s')
            results.update({k: v for k, v in stage_results.items() if k != 'timing_s'})
    results['timing_s']['total'] = round(sum(v for v in results['timing_s'].values() if v), 1)
    results['timing_s']['this_invocation'] = round(time.perf_counter() - start, 1)
    dataset.dump_json(results, bench.out / 'results.json')
    scores = load_scores(bench) if (bench.out / 'scores.npz').exists() else {}
    test_sets = bench.sets()[2] if scores else {}
    report.write_report(bench.out, results, scores, test_sets)
    return results
