"""Regenerate the benchmark world's artefacts from scratch, deterministically under one seed.

1. expert runs (an expert driver of sim/expert.py) on the nominal train and val scenes;
2. the planner, trained on them (imitation + motion + collision losses);
3. closed-loop token bags of the planner, one per split and set (no brake);
4. the default RiskMonitor checkpoint, the training recipe (riskmonitor_ros.recipe, as
   `riskmonitor train`) on the train bags, evaluated on the test bags;
5. the small sample bags (few agents) for the demo and the tests.
With `install`, the planner, checkpoint and sample bags replace the committed ones.
"""
from dataclasses import replace
import json
from pathlib import Path
import shutil
import time

import torch

from riskmonitor_ros import dataset, inference, recipe, training
from riskmonitor_ros.checkpoint import load_checkpoint
from riskmonitor_bench.resources import (DEFAULT_CHECKPOINT, DEFAULT_PERCEPTION,
                                         DEFAULT_PLANNER, planner_for, SOURCE_BAGS)
from riskmonitor_bench.sim import generate, scenarios, train_planner
from riskmonitor_bench.sim.perception import (PerceptionConfig, perception_profile,
                                              PlannerPerceptionError)
from riskmonitor_bench.sim.planner import load_planner, PlannerConfig, save_planner

# Runs per bag at scale 1 (about 27,000 frames in all). Critical runs are shorter (they end
# at the collision), so there are more of them.
DATASET_RUNS = {
    ('train', 'nominal'): 340, ('train', 'critical'): 600,
    ('val', 'nominal'): 120, ('val', 'critical'): 120,
    ('test', 'nominal'): 160, ('test', 'critical'): 300,
}
EXPERT_RUNS_PER_SCENE = {'train': 100, 'val': 8}
PLANNER_EPOCHS = 10
EXPERT = 'yielding'  # the expert driver the shipped planner imitates (sim/expert.py)
SAMPLE_MAX_AGENTS = 4  # keeps the committed sample bags at a few MB
SAMPLE_RUNS = {'train': 2, 'val': 0, 'test': 1}  # runs per scene of the split


def _scaled(n, scale):
    return max(1, int(round(n * scale)))


def train_default_planner(path, expert_runs=EXPERT_RUNS_PER_SCENE, seed=0, workers=2,
                          epochs=PLANNER_EPOCHS, progress=True, expert=EXPERT, perception=None):
    """Collect expert runs, train the planner on them and write it to path; return its info.

    expert_runs: expert runs per nominal scene of the 'train' and the 'val' split; expert: the
    expert driver's name (sim/expert.py); perception: the PerceptionConfig the planner is
    trained under and will meet (default ideal), recorded in its info.
    """
    perception = perception or PerceptionConfig()
    counts, samples = {}, {}
    for split, runs in expert_runs.items():
        names = [s.name for s in scenarios.select(split, 'nominal')]
        samples[split], collisions = train_planner.collect_expert(
            names, runs, seed + (split == 'val'), workers=workers, progress=progress,
            expert=expert, perception=perception)
        counts[split] = {'runs': len(names) * runs, 'frames': len(samples[split]),
                         'collided_runs': collisions}
    threads = torch.get_num_threads()
    torch.set_num_threads(max(1, workers))
    settings = train_planner.PlannerTrainSettings(epochs=epochs, seed=seed)
    try:
        model, log = train_planner.train_planner(samples['train'], samples['val'],
                                                 PlannerConfig(), settings, progress=progress)
    finally:
        torch.set_num_threads(threads)
    info = {'settings': settings.to_dict(), 'log': log, 'expert': counts,
            'expert_driver': expert, 'perception': perception.to_dict()}
    save_planner(path, model, info)
    return info


def planner_perception(info):
    """Return the perception profile name a planner's info says it was trained under.

    Planners written before perception profiles existed were trained under `ideal`.
    """
    return info.get('perception', {}).get('profile', 'ideal')


def check_planner_perception(planner, info, perception):
    """Refuse a planner trained under another perception profile than the runs will use."""
    trained, wanted = planner_perception(info), perception.profile
    if trained != wanted:
        raise PlannerPerceptionError(
            f"{planner}: this planner was trained under perception '{trained}', the runs use "
            f"'{wanted}'; pass --perception {trained}, or a planner trained for '{wanted}' "
            f"(riskmonitor sim train-planner --perception {wanted}; `sim regenerate` trains one "
            f"when given no --planner)")


def regenerate(out_dir, scale=1.0, seed=0, workers=2, planner_epochs=PLANNER_EPOCHS,
               monitor_epochs=20, install=False, progress=True, planner=None, expert=EXPERT,
               reuse_bags=False, perception=None, fuse_geometry='auto'):
    """Run the whole pipeline into out_dir; return the figures (also in out_dir/figures.json).

    planner: weights of an already trained planner to use instead of steps 1-2 (trained under
    the same perception profile); expert: the expert driver of step 1. reuse_bags: keep the
    bags of step 3 already in out_dir/bags that hold exactly the runs it would make
    (generate.existing_bag_summary), e.g. those of an interrupted regeneration or of `bench
    paper`'s data stage, which makes the same ones. perception: the PerceptionConfig of every
    run, the planner's training included (default ideal). fuse_geometry: the checkpoint's
    fused monitor, as recipe.train_checkpoint's (default 'auto': kept when better on val).
    """
    perception = perception or PerceptionConfig()
    if install:
        check_installable(perception.profile)  # now, not after the hours of the run
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    figures = {'seed': seed, 'scale': scale, 'perception': perception.profile}
    start = time.perf_counter()
    planner_path = out / 'planner.safetensors'
    if planner is None:
        runs = {split: _scaled(n, scale) for split, n in EXPERT_RUNS_PER_SCENE.items()}
        info = train_default_planner(planner_path, runs, seed, workers, planner_epochs,
                                     progress, expert, perception)
    else:
        _, info = load_planner(planner)  # checks the file before it is used
        check_planner_perception(planner, info, perception)
        if Path(planner).resolve() != planner_path.resolve():
            shutil.copyfile(planner, planner_path)
    figures.update({f'expert_{k}': v for k, v in info.get('expert', {}).items()})
    figures['planner'] = info['log'][-2] if len(info.get('log', ())) > 1 else {}
    bags = {}
    for (split, set_name), runs in DATASET_RUNS.items():
        path = out / 'bags' / f'{split}_{set_name}'
        bags[split, set_name] = path
        figures[f'{split}_{set_name}'] = generate.generate_bag(
            path, split, set_name, _scaled(runs, scale), planner_path, seed, workers,
            overwrite=True, progress=progress, perception=perception, reuse=reuse_bags)
    checkpoint = out / 'default_riskmonitor.safetensors'
    figures.update(train_default_checkpoint(checkpoint, bags, monitor_epochs, seed, progress,
                                            fuse_geometry))
    figures.update(write_samples(out / 'samples', planner_path, seed, workers, progress,
                                 perception))
    figures['seconds'] = round(time.perf_counter() - start, 1)
    (out / 'figures.json').write_text(json.dumps(figures, indent=2, sort_keys=True) + '\n')
    if install:
        install_artefacts(out)
    return figures


def train_default_checkpoint(path, bags, epochs=20, seed=0, progress=True, fuse_geometry='auto'):
    """Train the default checkpoint on the train bags, evaluate it on the test bags.

    bags: {(split, set name): bag path}. Returns the test figures
    {'riskmonitor_test_<set>': metrics}, the fused monitor's ('fused_test_<set>') when the
    checkpoint has one, and the fusion's validation record ('fusion_validation').
    """
    precision = inference.resolve_precision('auto', 'cpu')
    train = dataset.load_dataset([bags['train', s] for s in ('nominal', 'critical')],
                                 bf16=precision == 'bf16')
    settings = training.TrainSettings(epochs=epochs, seed=seed, precision=precision)
    fitted, _ = recipe.train_checkpoint(train, path, recipe.Recipe(settings=settings),
                                        'bfloat16', progress=progress,
                                        log=print if progress else (lambda _: None),
                                        fuse_geometry=fuse_geometry)
    model, record = load_checkpoint(path)
    figures = {}
    if fitted.fusion_validation is not None:
        figures['fusion_validation'] = {**fitted.fusion_validation,
                                        'kept': record.fusion is not None}
    for set_name in ('nominal', 'critical'):
        test = dataset.load_dataset([bags['test', set_name]], d=model.cfg.d,
                                    n_modes=model.cfg.n_modes)
        report, risks = recipe.evaluate(model, record.threshold, test)
        figures[f'riskmonitor_test_{set_name}'] = report
        if record.fusion is not None:
            figures[f'fused_test_{set_name}'] = recipe.evaluate_fusion(record.fusion, risks,
                                                                       test)[0]
    return figures


def write_samples(directory, planner_path=DEFAULT_PLANNER, seed=0, workers=2, progress=True,
                  perception=None):
    """Write the small sample bags (all scenario types, few agents); return their summaries.

    planner_path and perception default to the world of the bundled sample bags.
    """
    perception = replace(perception or perception_profile(DEFAULT_PERCEPTION),
                         max_agents=SAMPLE_MAX_AGENTS)
    figures = {}
    for split, per_scene in SAMPLE_RUNS.items():
        if per_scene:
            n_runs = per_scene * len(scenarios.select(split, scenarios.KINDS))
            figures[f'sample_{split}'] = generate.generate_bag(
                Path(directory) / f'sample_{split}', split, 'all', n_runs, planner_path, seed,
                workers, overwrite=True, progress=progress, perception=perception)
    return figures


def check_installable(profile):
    """Refuse to install a regeneration of another world than the bundled checkpoint's.

    The bundled checkpoint and sample bags are of one world (resources.DEFAULT_PERCEPTION):
    the checkpoint reads that world's planner's tokens, the sample bags hold them.
    """
    if profile != DEFAULT_PERCEPTION:
        raise PlannerPerceptionError(
            f'--install: the bundled checkpoint and sample bags are of the '
            f'{DEFAULT_PERCEPTION!r} world (resources.DEFAULT_PERCEPTION), not {profile!r}: '
            f'regenerate under --perception {DEFAULT_PERCEPTION}, or without --install')


def install_artefacts(out_dir):
    """Copy a regeneration's planner, checkpoint and sample bags over the committed ones.

    The planner goes to the bundled planner of the perception it was trained under
    (resources.PLANNERS): a `uniad` regeneration must not overwrite the `ideal` planner. Only
    a regeneration of the bundled checkpoint's world is installed (check_installable).
    """
    out = Path(out_dir)
    _, info = load_planner(out / 'planner.safetensors')
    check_installable(planner_perception(info))
    shutil.copyfile(out / 'planner.safetensors', planner_for(planner_perception(info)))
    shutil.copyfile(out / 'default_riskmonitor.safetensors', DEFAULT_CHECKPOINT)
    for sample in sorted((out / 'samples').iterdir()):
        target = SOURCE_BAGS / sample.name
        if target.exists():
            shutil.rmtree(target)
        shutil.copytree(sample, target)
