"""The training recipe: from token frames to a checkpoint, the same for every caller.

`riskmonitor train`, the benchmark world's regeneration and `bench paper` all make their
checkpoints here: a split by whole sequences (drives), the ensemble size (fixed, or chosen on
validation AP), the bagged ensemble trained on the train frames, the brake threshold chosen on
the validation frames (max F1), and the record that makes the checkpoint self-describing.
"""
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from riskmonitor_ros import (bag, calibration, checkpoint, dataset, fusion, metrics, shift,
                             thresholds, training)
from riskmonitor_ros.errors import RecipeError  # raised here; defined without torch
from riskmonitor_ros.inference import inference_model
from riskmonitor_ros.model import INPUTS, ModelConfig

# Time-to-collision horizons when the training frames have per-step losses: within 1, 2 and 3 s
# at the benchmark world's 0.5 s plan steps, the last the whole plan.
DEFAULT_HORIZON_STEPS = (2, 4, 6)
# What the record keeps of a horizon's validation metrics.
HORIZON_METRICS = ('frames', 'positives', 'auroc', 'ap', 'ece')


@dataclass
class Recipe:
    """What is trained: the architecture's choices and the optimisation settings."""

    model: str = 'riskmonitor'  # or 'lpfcn', the plan-token-only baseline
    inputs: str = INPUTS[0]  # the tokens a riskmonitor model reads (the feature ablation)
    ensemble: int | str = 4  # bagging ensemble size, or 'auto': best validation AP
    layers: int = 1  # cross-attention decoder layers; the paper finds one enough
    val_split: float = 0.2  # share of frames, as whole sequences, held out for validation
    settings: training.TrainSettings = field(default_factory=training.TrainSettings)
    widths: dict = field(default_factory=dict)  # other ModelConfig fields (n_heads, ffn_dim, ...)
    # Time-to-collision horizons in plan steps (ModelConfig.horizon_steps); None: the default
    # horizons when every training frame has per-step losses, else none (fit logs which).
    horizon_steps: tuple | None = None

    def config(self, data, n_members):
        """Return the ModelConfig of this recipe for a dataset's token geometry."""
        horizons = {}
        if self.horizon_steps:  # plan_steps: N_T of the per-step losses
            horizons = {'horizon_steps': tuple(self.horizon_steps),
                        'plan_steps': data.collision_loss_steps.shape[1]}
        return ModelConfig(model=self.model, d=data.d, n_modes=data.n_modes,
                           n_members=n_members, n_layers=self.layers, inputs=self.inputs,
                           **horizons, **self.widths)


@dataclass
class Fitted:
    """A trained ensemble with its threshold and what validation said of it."""

    model: object
    threshold: float
    threshold_rule: str
    validation: dict  # metrics.classification_report of the validation frames ({} if none)
    log: dict  # training.train_ensemble's log
    selection: dict = field(default_factory=dict)  # ensemble size -> validation AP ('auto')
    thresholds: dict = field(default_factory=dict)  # thresholds.record_risks of validation
    shift: object = None  # shift.ShiftModel of the training frames
    fusion: object = None  # fusion.Fusion with the planner's geometry (train_checkpoint)
    fusion_validation: dict = None  # the fitted fusion's validation record, kept or not


def split(data, recipe):
    """Return (train index, val index): whole sequences, seeded by the recipe's seed."""
    return dataset.split_by_sequence(data, recipe.val_split,
                                     np.random.default_rng(recipe.settings.seed))


def with_horizons(recipe, data, train_idx, log=print):
    """Return the recipe with its horizon steps decided for these training frames.

    Unset, they are DEFAULT_HORIZON_STEPS (those within the plan and with a collision among
    the training frames) when every training frame has per-step losses, else none. Set, they
    need per-step losses on every training frame and a collision within each. A line of `log`
    says which.
    """
    train_idx = np.asarray(train_idx)
    missing = int((~data.has_loss_steps[train_idx]).sum())
    n_steps = data.collision_loss_steps.shape[1]
    if recipe.horizon_steps is None and missing:
        log(f'no time-to-collision horizons: {missing} of {train_idx.size} training frames '
            f'have no per-step collision loss ({bag.COLLISION_LOSS_STEPS_TOPIC})')
        return replace(recipe, horizon_steps=())
    if recipe.horizon_steps is None:
        steps = tuple(k for k in DEFAULT_HORIZON_STEPS if k <= n_steps)
    else:
        steps = tuple(recipe.horizon_steps)
        if not steps:
            log('no time-to-collision horizons: none asked for')
            return replace(recipe, horizon_steps=())
        if missing:
            raise RecipeError(f'horizons {list(steps)} need per-step collision losses '
                              f'({bag.COLLISION_LOSS_STEPS_TOPIC}), which {missing} of '
                              f'{train_idx.size} training frames lack')
    try:
        positives = dataset.horizon_labels(data, steps, train_idx).sum(axis=0)
    except ValueError as err:  # a horizon longer than the plan
        raise RecipeError(str(err)) from None
    if recipe.horizon_steps is not None and not positives.all():
        raise RecipeError(f'no training frame has a collision within '
                          f'{steps[int(np.argmin(positives))]} plan steps')
    unseen = [k for k, n in zip(steps, positives) if not n]
    steps = tuple(k for k in steps if k not in unseen)
    step_s = recipe.widths.get('step_s', ModelConfig.step_s)
    log(f'time-to-collision horizons: {", ".join(f"{k * step_s:g} s" for k in steps)} '
        f'({", ".join(map(str, steps))} of {n_steps} plan steps)' if steps
        else 'no time-to-collision horizons')
    if unseen:
        log(f'  left out: {", ".join(map(str, unseen))} steps, no training collision within')
    return replace(recipe, horizon_steps=steps)


def horizon_prior_shift(train_log, train_data, train_idx, horizon_steps):
    """Return the horizons' prior shifts (E, H): calibration.prior_shift on each one's counts."""
    positives = dataset.horizon_labels(train_data, horizon_steps, train_idx).sum(axis=0)
    alphas = train_log['horizon_focal_alpha']  # (E, H)
    columns = [calibration.prior_shift(int(n), len(train_idx) - int(n),
                                       train_log['subset_sizes'], [a[k] for a in alphas])
               for k, n in enumerate(positives)]
    return [list(row) for row in zip(*columns)]  # (E, H)


def horizon_report(model, val_data, val_idx, device='cpu'):
    """Return validation metrics per horizon (HORIZON_METRICS, with steps and seconds).

    Empty without horizons or validation frames; without per-step losses on every validation
    frame, each horizon says so instead of giving metrics.
    """
    cfg = model.cfg
    if not cfg.horizon_steps or not len(val_idx):
        return []
    if not val_data.has_loss_steps[val_idx].all():
        return [{'steps': k, 'seconds': s, 'unlabelled': 'validation frames without per-step '
                 'collision losses'} for k, s in zip(cfg.horizon_steps, cfg.horizon_s)]
    labels = dataset.horizon_labels(val_data, cfg.horizon_steps, val_idx)
    risks, _ = training.score_horizons(model, val_data, val_idx, device=device)
    report = []
    for j, (k, seconds) in enumerate(zip(cfg.horizon_steps, cfg.horizon_s)):
        metrics_k = metrics.classification_report(labels[:, j], risks[:, j])
        report.append({'steps': k, 'seconds': seconds,
                       **{m: metrics_k[m] for m in HORIZON_METRICS if m in metrics_k}})
    return report


def _train_and_validate(train_data, train_idx, val_data, val_idx, cfg, recipe, device,
                        progress):
    model, log = training.train_ensemble(train_data, train_idx, cfg, recipe.settings, device,
                                         progress=progress)
    risks, members = training.score_dataset(model, val_data, val_idx, device=device)
    labels = val_data.labels[val_idx]
    report = metrics.classification_report(labels, risks) if val_idx.size else {}
    return model, log, labels, members, report


def fit(train_data, train_idx, val_data, val_idx, recipe, device='cpu', progress=True,
        log=print):
    """Train the recipe's ensemble on train frames, choose its threshold on val; return Fitted."""
    if recipe.settings.objective != 'classification':  # a node checkpoint holds a classifier
        raise RecipeError(f'objective {recipe.settings.objective!r} makes no checkpoint: use '
                          'training.train_ensemble and training.score_regression')
    train_idx, val_idx = np.asarray(train_idx), np.asarray(val_idx)
    n_pos = int(train_data.labels[train_idx].sum())
    if n_pos == 0:
        raise RecipeError('the training frames have no collision frame (collision_loss > 0)')
    recipe = with_horizons(recipe, train_data, train_idx, log)
    val_labels = val_data.labels[val_idx]
    val_has_both = 0 < val_labels.sum() < val_idx.size
    selection = {}
    if recipe.ensemble == 'auto':
        if not val_has_both:
            raise RecipeError('--ensemble auto needs validation frames of both classes')
        n_neg = train_idx.size - n_pos
        for n in (n for n in training.ENSEMBLE_CANDIDATES if n <= n_neg):
            *_, report = _train_and_validate(train_data, train_idx, val_data, val_idx,
                                             recipe.config(train_data, n), recipe, device,
                                             progress)
            selection[n] = report['ap']
            log(f'  ensemble {n:2d}: validation AP {100 * report["ap"]:.1f} %')
        n_members = max(selection, key=selection.get)
    else:
        n_members = int(recipe.ensemble)
    model, train_log, labels, raw_members, raw_report = _train_and_validate(
        train_data, train_idx, val_data, val_idx, recipe.config(train_data, n_members), recipe,
        device, progress)
    model.calibration = fit_calibration(train_log, n_pos, train_idx.size - n_pos, raw_members,
                                        labels, val_data.sequence[val_idx],
                                        recipe.settings.seed)
    if model.cfg.horizon_steps:
        model.calibration.horizon_shift = horizon_prior_shift(
            train_log, train_data, train_idx, model.cfg.horizon_steps)
    risks, _ = training.score_dataset(model, val_data, val_idx, device=device)
    report = metrics.classification_report(labels, risks) if val_idx.size else {}
    if raw_report:
        report['uncalibrated'] = {k: raw_report[k] for k in ('ece', 'ece15') if k in raw_report}
    horizons = horizon_report(model, val_data, val_idx, device)
    if horizons:
        report['horizons'] = horizons
        log('  validation AUROC within ' + ', '.join(
            f'{h["seconds"]:g} s {100 * h["auroc"]:.1f} %' if 'auroc' in h
            else f'{h["seconds"]:g} s n/a' for h in horizons))
    record = thresholds.record_risks(labels, risks)
    shift_model = shift.fit_shift(shift.frame_features(train_data, train_idx),
                                  shift.frame_features(val_data, val_idx))
    return Fitted(model, record['max_f1'],
                  'max F1 on validation' if val_has_both else 'default 0.5', report, train_log,
                  selection, record, shift_model)


def fit_calibration(train_log, n_pos, n_neg, val_members, val_labels, val_sequence, seed=0):
    """Return the Calibration of a trained ensemble: prior shift, then a map fitted on val.

    val_members: the raw member risks (E, F) of the validation frames.
    """
    shift = calibration.prior_shift(n_pos, n_neg, train_log['subset_sizes'],
                                    train_log['focal_alpha'])
    if not len(val_labels):
        return calibration.Calibration(shift)
    return calibration.fit_calibration(val_members, val_labels, shift, val_sequence, seed)


def record(fitted, data, train_idx, val_idx, recipe, extra=None):
    """Return the checkpoint record (info) of a Fitted ensemble trained on `data`."""
    return {
        'planner_tokens': {'d': data.d, 'n_modes': data.n_modes},
        'data': {**dataset.describe(data), 'bags': [Path(p).name for p in data.bag_paths],
                 'train_frames': int(np.asarray(train_idx).size),
                 'val_frames': int(np.asarray(val_idx).size)},
        'validation': fitted.validation,
        'threshold_rule': fitted.threshold_rule,
        'calibration': fitted.model.calibration.to_dict(),
        'thresholds': fitted.thresholds,
        'settings': recipe.settings.to_dict(),
        'training': fitted.log,
        'ensemble_selection_val_ap': {str(k): v for k, v in fitted.selection.items()},
        **(extra or {}),
    }


def train_checkpoint(data, out, recipe, weights_dtype='float32', device='cpu', progress=True,
                     log=print, fuse_geometry=False):
    """Split `data`, fit the recipe, write the checkpoint to `out`; return (Fitted, split).

    fuse_geometry: also fit the fused monitor (fusion.py) on the validation frames, from the
    bags' prediction topics, and record it (Fitted.fusion); 'auto' records it only when its
    cross-validated validation AP is above the tokens' (fusion.beats_tokens), so the checkpoint
    is the better of the two monitors on validation.
    """
    if fuse_geometry not in (False, True, 'auto'):
        raise ValueError(f"fuse_geometry must be False, True or 'auto', got {fuse_geometry!r}")
    train_idx, val_idx = split(data, recipe)
    log(f'{len(data)} frames in {np.unique(data.sequence).size} sequences: train '
        f'{train_idx.size} ({int(data.labels[train_idx].sum())} collision), validation '
        f'{val_idx.size} ({int(data.labels[val_idx].sum())} collision)')
    geometry = fusion.load_geometry(data, data.n_modes) if fuse_geometry else None
    fitted = fit(data, train_idx, data, val_idx, recipe, device, progress, log)
    extra = {}
    if fuse_geometry:
        val_risk = training.score_folded(inference_model(fitted.model, 'fp32'), data,
                                         val_idx)[0]
        fitted.fusion = fusion.fit_fusion(val_risk, [geometry[i] for i in val_idx],
                                          data.labels[val_idx], groups=data.sequence[val_idx])
        v = fitted.fusion_validation = fitted.fusion.validation
        cv = 'n/a' if v['ap_fused_cv'] is None else f"{100 * v['ap_fused_cv']:.1f}"
        keep = fuse_geometry is True or fusion.beats_tokens(fitted.fusion)
        log(f"fused monitor: validation AP {cv} (cross-validated) against the tokens' "
            f"{100 * v['ap_tokens']:.1f}: {'kept' if keep else 'not kept'}")
        if keep:
            extra['fusion'] = fitted.fusion.to_dict()
        else:
            fitted.fusion = None
    checkpoint.save_checkpoint(out, fitted.model, fitted.threshold,
                               record(fitted, data, train_idx, val_idx, recipe, extra),
                               weights_dtype, fitted.shift)
    return fitted, (train_idx, val_idx)


def evaluate_fusion(fusion_, token_risk, data):
    """Return (the metrics of a checkpoint's fused monitor at its threshold, fused risks).

    token_risk: the checkpoint's own risks of data's frames (evaluate's); the geometry comes
    from the bags' prediction topics, as the node receives it.
    """
    fused = fusion_.score(token_risk, fusion.load_geometry(data, data.n_modes))
    report = {**metrics.classification_report(data.labels, fused),
              'threshold': float(fusion_.threshold),
              'alarms': int((fused >= fusion_.threshold).sum())}
    return report, fused


def evaluate(model, threshold, data, batch_size=256, device='cpu', progress=False):
    """Return (the paper's metrics with alarms at `threshold`, risks) of a model on `data`."""
    risks, _ = training.score_dataset(model, data, batch_size=batch_size, device=device,
                                      progress=progress)
    report = metrics.classification_report(data.labels, risks)
    report['threshold'] = float(threshold)
    report['alarms'] = int((risks >= threshold).sum())
    return report, risks
