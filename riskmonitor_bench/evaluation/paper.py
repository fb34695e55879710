"""`riskmonitor bench paper`: the paper's evaluation on the benchmark world, end to end.

Stages, each writing under the output directory:
1. data: token bags of the shipped planner on disjoint train / val / test scenes; the critical
   test set balanced by the appendix's integer program over a pool of runs per scene;
2. open loop: RiskMonitor and LP-FCN (bagging, focal loss, mixup) trained on the train bags,
   thresholds and the GMM's sigma0 chosen on val, every method scored on both test sets with
   scene-bootstrap confidence intervals;
3. ablations: ensemble size (with its focal alpha), mixup alpha, decoder layers, inputs;
4. closed loop: the critical test scenes under four policies (planner alone, corridor brake,
   RiskMonitor at the validation threshold, oracle), the nominal test scenes for false brakes,
   and one full set with RiskMonitor in the loop through real ROS topics, compared decision by
   decision with the in-process path;
5. the report: results.json, report.md and PNG plots.
`quick` runs every stage at a small scale (CI); the figures it gives are not the paper's.
"""
from dataclasses import asdict, dataclass, field, replace
import json
from pathlib import Path
import time

import numpy as np
import torch

from riskmonitor_ros import checkpoint, dataset, metrics, recipe, thresholds, training
from riskmonitor_ros.inference import inference_model
from riskmonitor_ros.model import ModelConfig
from riskmonitor_bench import resources
from riskmonitor_bench.evaluation import (actionable, baselines, closed_loop, frames, report,
                                          ros_loop)
from riskmonitor_bench.evaluation.balance import balance_runs
from riskmonitor_bench.evaluation.bootstrap import bootstrap
from riskmonitor_bench.evaluation.timing import median_ms
from riskmonitor_bench.sim import generate, pipeline, scenarios

TEST_SETS = ('nominal', 'critical')
METRIC_KEYS = ('auroc', 'ap', 'pr30', 'pr50', 'pr70', 'pr100', 'ece', 'recall_at_fpr5')
# The training bags' run counts are the benchmark world's (pipeline.DATASET_RUNS); the balanced
# critical test set replaces the round-robin one.
DATA_BAGS = (('train', 'nominal'), ('train', 'critical'), ('val', 'nominal'),
             ('val', 'critical'), ('test', 'nominal'))


@dataclass
class BenchSettings:
    """Sizes of every stage; `full()` is the documented run, `quick()` the CI one."""

    scale: float = 1.0  # times pipeline.DATASET_RUNS
    # Runs per critical test scene to balance from (the paper ran 100 before its ILP): the
    # high-share scenes need about 160 each to outweigh 45 runs of the low-share side scenes.
    pool_runs: int = 200
    min_runs: int = 45  # balanced set: runs per scene at least (the paper's 45)
    max_runs: int = 1200  # balanced set: runs in all at most (the paper's 1200)
    share_low: float = 0.46
    share_high: float = 0.54
    epochs: int = 20
    members: int = 4
    mixup_alpha: float = 1.0  # the paper's best on NeuroNCAP
    ablation_epochs: int = 20
    ensemble_sizes: tuple = (1, 2, 3, 4, 6, 12)
    mixup_alphas: tuple = (0.0, 1.0, 3.0)
    layers: tuple = (1, 2, 3)
    inputs: tuple = ('plan', 'motion', 'plan+motion')
    mc_dropout_k: int = 10
    n_boot: int = 1000
    critical_runs_per_scene: int = 20  # closed loop, per critical test scene and policy
    nominal_runs_per_scene: int = 10  # closed loop, per nominal test scene and policy
    ros_runs_per_scene: int = 20  # the set run through ROS (critical test scenes)
    seed: int = 0
    workers: int = 2

    @classmethod
    def full(cls, **overrides):
        """Return the documented full run's settings."""
        return replace(cls(), **overrides)

    @classmethod
    def quick(cls, **overrides):
        """Return the CI run's settings: every stage, tiny sizes.

        At scale 0.1 the nominal test set's 16 runs include two that collide (the first 6, at
        0.04, had none), so both test sets' metrics are computed.
        """
        return replace(cls(scale=0.1, pool_runs=8, min_runs=1, max_runs=60, epochs=3,
                           ablation_epochs=2, ensemble_sizes=(1, 2, 4), mixup_alphas=(0.0, 1.0),
                           layers=(1, 2), mc_dropout_k=5, n_boot=100,
                           critical_runs_per_scene=1, nominal_runs_per_scene=1,
                           ros_runs_per_scene=1), **overrides)


@dataclass
class EvalSet:
    """One labelled set: its planner outputs, which carry its tokens (frames.tokens)."""

    name: str
    frames: frames.PlannerFrames

    @property
    def tokens(self):
        """Return the set's TokenDataset."""
        return self.frames.tokens


@dataclass
class Bench:
    """A run of the benchmark: settings, output directory, timings and results so far."""

    out: Path
    settings: BenchSettings
    progress: bool = True
    domain_id: int | None = None  # of the closed loop through ROS
    timing_s: dict = field(default_factory=dict)
    results: dict = field(default_factory=dict)

    def log(self, text):
        """Print a stage message (always: a long benchmark should say what it is doing)."""
        print(f'[bench paper] {text}', flush=True)


# ----------------------------------------------------------------------------- 1. data

def _bag_path(bench, split, set_name):
    return bench.out / 'data' / f'{split}_{set_name}'


def balanced_critical_test(bench):
    """Run a pool of runs per critical test scene; write the integer program's prefix of each."""
    s = bench.settings
    names = [sc.name for sc in scenarios.select('test', scenarios.CRITICAL_KINDS)]
    specs = generate.scene_run_specs('test', {n: s.pool_runs for n in names}, s.seed)
    pool = {n: [] for n in names}
    results = generate.imap_runs(specs, resources.PLANNER_PATH, s.workers)
    for meta, frames_ in _bar(bench, results, len(specs), 'critical test pool runs'):
        pool[meta['scene']].append((meta, frames_))
    solution = balance_runs([[m['frames'] for m, _ in pool[n]] for n in names],
                            [[m['collision_frames'] for m, _ in pool[n]] for n in names],
                            s.min_runs, s.share_low, s.share_high, s.max_runs)
    counts = dict(zip(names, solution.runs.tolist()))
    chosen = [run for n in names for run in pool[n][:counts[n]]]
    summary = generate.write_runs(
        _bag_path(bench, 'test', 'critical'), chosen, resources.PLANNER_PATH,
        {'riskmonitor.split': 'test', 'riskmonitor.set': 'critical',
         'riskmonitor.seed': str(s.seed), 'riskmonitor.balance': json.dumps(counts)},
        overwrite=True, progress=False)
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
                                        runs, resources.PLANNER_PATH, s.seed, s.workers,
                                        overwrite=True, progress=bench.progress)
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


def train_method(name, train_set, val_set, settings, cfg_overrides=None, train_overrides=None):
    """Train an ensemble on all train frames with the training recipe, its threshold on val.

    Returns (EnsembleMethod, train log).
    """
    train = training.TrainSettings(**{'epochs': settings.epochs,
                                      'mixup_alpha': settings.mixup_alpha,
                                      'seed': settings.seed, **(train_overrides or {})})
    recipe_ = recipe.Recipe(ensemble=settings.members, settings=train, **(cfg_overrides or {}))
    fitted = recipe.fit(train_set.tokens, np.arange(len(train_set.tokens)), val_set.tokens,
                        np.arange(len(val_set.tokens)), recipe_, progress=False)
    return (EnsembleMethod(name, fitted.model, fitted.threshold, fitted),
            {'config': fitted.model.cfg.to_dict(), 'settings': train.to_dict(),
             'focal_alpha': fitted.log['focal_alpha'],
             'final_loss': fitted.log['epochs'][-1]['loss']})


def report_metrics(labels, scores, is_probability):
    """Return the table's metrics (fractions); ECE only for probabilities."""
    report = metrics.classification_report(labels, np.clip(scores, 0, 1) if is_probability
                                           else (scores - scores.min())
                                           / max(np.ptp(scores), 1e-12))
    out = {k: report.get(k) for k in METRIC_KEYS}
    if not is_probability:
        out['ece'] = None
    return out


def evaluate(labels, scores, eval_set, is_probability, n_boot, seed):
    """Return the metrics with 95 % scene-bootstrap intervals under 'ci'."""
    labels = np.asarray(labels, dtype=bool)
    point = report_metrics(labels, scores, is_probability)
    ci = bootstrap(lambda index: report_metrics(labels[index], scores[index], is_probability),
                   labels.size, eval_set.frames.scene, n_boot, seed,
                   runs=eval_set.frames.sequence)
    replicates = ci.pop('_replicates')
    return {**point, 'ci': {k: ci.get(k) for k in METRIC_KEYS if point[k] is not None},
            'bootstrap_replicates': replicates}


def open_loop(bench, train_set, val_set, test_sets):
    """Train the learned monitors, fit the baselines, score both test sets."""
    s = bench.settings
    methods, logs = {}, {}
    for name, cfg in (('RiskMonitor', {}), ('LP-FCN', {'model': 'lpfcn'})):
        bench.log(f'training {name} ({s.members} members, {s.epochs} epochs)')
        methods[name], logs[name] = train_method(name, train_set, val_set, s, cfg)
    methods['RBD'] = baselines.RBD()  # the top-scored mode of each agent, as a planner's loss
    methods['RBD (all modes)'] = baselines.RBD(mode='all')  # every mode an agent of its own
    methods['GMM'] = baselines.GMM()
    methods['MC Dropout'] = baselines.MCDropout(k=s.mc_dropout_k, seed=s.seed)
    results, scores = {}, {}
    for name, method in methods.items():
        bench.log(f'{name}: fit on validation, score the test sets')
        method.fit(val_set.frames)
        for eval_set in test_sets.values():
            risk = np.asarray(method.score(eval_set.frames), dtype=np.float64)
            scores[eval_set.name, name] = risk
            results.setdefault(eval_set.name, {})[name] = evaluate(
                eval_set.frames.labels, risk, eval_set, method.is_probability, s.n_boot, s.seed)
    extras = {'training': logs, 'thresholds': {n: methods[n].threshold for n in logs},
              'gmm_sigma0': getattr(methods['GMM'], 'sigma0', None)}
    return methods, results, scores, extras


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


# ----------------------------------------------------------------------------- 3. ablations

def ablations(bench, train_set, val_set, test_sets, reference):
    """Retrain one factor at a time; return {factor: {value: {set: {auroc, ap}}}}."""
    s = bench.settings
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
    return out


# ----------------------------------------------------------------------------- 4. actionable

def actionable_stage(bench, methods, scores, train_set, val_set, test_sets):
    """Calibration before and after, the threshold modes, the shift study (actionable.py)."""
    learned = {name: methods[name] for name in ('RiskMonitor', 'LP-FCN')}
    monitor = methods['RiskMonitor']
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
    return result


# ----------------------------------------------------------------------------- 5. closed loop

def closed_loop_stage(bench, checkpoint_path, threshold, mode_thresholds=None):
    """Run the four policies in-process, then one full set through ROS; compare them.

    mode_thresholds: {threshold mode: threshold} of extra RiskMonitor rows, one per mode
    (policy 'riskmonitor[<mode>]'), on the same runs.
    """
    s = bench.settings
    records = []
    for set_name, runs in (('critical', s.critical_runs_per_scene),
                           ('nominal', s.nominal_runs_per_scene)):
        records += closed_loop.run_closed_loop(
            'test', set_name, runs, closed_loop_policies(), checkpoint_path, threshold,
            resources.PLANNER_PATH, s.seed, s.workers, bench.progress)
        for mode, mode_threshold in (mode_thresholds or {}).items():
            extra = closed_loop.run_closed_loop(
                'test', set_name, runs, ('riskmonitor',), checkpoint_path, mode_threshold,
                resources.PLANNER_PATH, s.seed, s.workers, bench.progress)
            records += [{**r, 'policy': f'riskmonitor[{mode}]'} for r in extra]
    summary = closed_loop.summarize_closed_loop(records)
    bench.log('closed loop through ROS: riskmonitor_node in its own process')
    ros_records = ros_loop.run_ros_closed_loop(
        'test', 'critical', s.ros_runs_per_scene, checkpoint_path, threshold,
        resources.PLANNER_PATH, s.seed, domain_id=bench.domain_id, progress=bench.progress)
    inprocess = [r for r in records if r['policy'] == 'riskmonitor'
                 and r['scenario_type'] in scenarios.CRITICAL_KINDS]
    if s.ros_runs_per_scene != s.critical_runs_per_scene:
        inprocess = closed_loop.run_closed_loop(
            'test', 'critical', s.ros_runs_per_scene, ('riskmonitor',), checkpoint_path,
            threshold, resources.PLANNER_PATH, s.seed, s.workers, bench.progress)
    summary['ros_vs_inprocess'] = ros_loop.compare_decisions(ros_records, inprocess)
    summary['ros_runs'] = len(ros_records)
    return summary, records


def closed_loop_policies():
    """Return the policies of the closed-loop table, in its order."""
    return ('planner', 'corridor', 'riskmonitor', 'oracle')


# ----------------------------------------------------------------------------- the run

def _bar(bench, iterable, total, desc):
    from tqdm import tqdm

    return tqdm(iterable, total=total, desc=desc, unit='run' if 'run' in desc else 'it',
                disable=not bench.progress, leave=False)


def _stage(bench, name):
    class Timer:
        def __enter__(self):
            bench.log(f'stage {name}')
            self.start = time.perf_counter()

        def __exit__(self, *exc):
            bench.timing_s[name] = round(time.perf_counter() - self.start, 1)
            bench.log(f'stage {name} done in {bench.timing_s[name]:.0f} s')
    return Timer()


def run(out_dir, settings, progress=True, reuse_data=False, quick=False, domain_id=None):
    """Run the whole benchmark into out_dir; return the results dict (also results.json)."""
    bench = Bench(Path(out_dir), settings, progress, domain_id=domain_id)
    bench.out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    threads = torch.get_num_threads()
    torch.set_num_threads(max(1, settings.workers))
    try:
        with _stage(bench, 'data'):
            figures_path = bench.out / 'data' / 'figures.json'
            if reuse_data and figures_path.exists():
                data_figures = json.loads(figures_path.read_text())
            else:
                data_figures = make_data(bench)
                dataset.dump_json(data_figures, figures_path)
            train_set = load_set(bench, 'train', [_bag_path(bench, 'train', k)
                                                  for k in TEST_SETS])
            val_set = load_set(bench, 'val', [_bag_path(bench, 'val', k) for k in TEST_SETS])
            test_sets = {k: load_set(bench, k, [_bag_path(bench, 'test', k)])
                         for k in TEST_SETS}
        with _stage(bench, 'open_loop'):
            methods, open_results, scores, extras = open_loop(bench, train_set, val_set,
                                                              test_sets)
            extras['cost'] = method_costs(methods, test_sets['critical'])
            monitor = methods['RiskMonitor']
            ckpt = bench.out / 'checkpoints' / 'riskmonitor.safetensors'
            checkpoint.save_checkpoint(ckpt, monitor.model, monitor.threshold,
                                       {'bench': 'paper', 'settings': asdict(settings),
                                        **extras['training']['RiskMonitor'],
                                        'calibration': monitor.model.calibration.to_dict(),
                                        'thresholds': monitor.fitted.thresholds},
                                       shift=monitor.fitted.shift)
        with _stage(bench, 'actionable'):
            actionable_results = actionable_stage(bench, methods, scores, train_set, val_set,
                                                  test_sets)
        with _stage(bench, 'ablations'):
            ablation_results = ablations(bench, train_set, val_set, test_sets, monitor)
        with _stage(bench, 'closed_loop'):
            mode_thresholds = {m: r['threshold'] for m, r in
                               actionable_results['threshold_modes'].items()
                               if m != 'max_f1' and 'threshold' in r}
            closed, _ = closed_loop_stage(bench, ckpt, monitor.threshold, mode_thresholds)
    finally:
        torch.set_num_threads(threads)
    results = {
        'open_loop': open_results,
        # The table is per critical scenario type; nominal collisions stand apart.
        'closed_loop': {k: v for k, v in closed['closed_loop'].items() if k != 'nominal'},
        'nominal_closed_loop': closed['closed_loop'].get('nominal'),
        'closed_loop_runs': closed.get('runs'),
        'false_brake_rate': closed['false_brake_rate'],
        'speed_loss': closed.get('speed_loss'),
        'ros_vs_inprocess': closed['ros_vs_inprocess'],
        'ablations': ablation_results,
        'actionable': actionable_results,
        'open_loop_extras': extras,
        'data': data_figures,
        'settings': asdict(settings),
        'quick': bool(quick),
        'timing_s': {**bench.timing_s, 'total': round(time.perf_counter() - start, 1)},
    }
    dataset.dump_json(results, bench.out / 'results.json')
    report.write_report(bench.out, results, scores, test_sets)
    return results
