"""The paper's evaluation, part 5: a risk you can act on.

- calibration: ECE (10 and 15 bins) and AUROC of the learned monitors before and after their
  calibration, per test set, with reliability plots;
- threshold modes: the brake threshold of each mode (thresholds.py) and what it gives on the
  test sets frame by frame (alarms on safe nominal frames, missed collision frames against the
  budget); the closed-loop rows per mode come from the closed-loop stage;
- shift: a RiskMonitor trained without one scene kind, its shift signals (token distance,
  member spread) scored as detectors of that kind's test frames (AUROC), and how the risk's AP
  on those frames drops against the model that saw the kind in training.
"""
import dataclasses

import numpy as np

from riskmonitor_ros import metrics, plots, shift, thresholds, training

HELD_OUT_KIND = 'side'  # a critical kind of its own: crossing traffic; nominal train has none
MODE_BUDGETS = {'max_f1': {}, 'false_alarm': {'false_alarm_budget': 0.02},
                'miss': {'miss_budget': 0.1}}


def uncalibrated(method):
    """Return the method's risks without calibration, as a function of PlannerFrames."""
    model = method.model

    def score(frames_):
        saved = getattr(model, 'calibration', None)
        model.calibration = None
        try:
            return training.score_dataset(model, frames_.tokens)[0].astype(np.float64)
        finally:
            model.calibration = saved
    return score


def calibration_table(methods, test_sets, plot_dir):
    """Return {set: {method: ECE / AUROC before and after, the map}}; write reliability plots."""
    plot_dir.mkdir(parents=True, exist_ok=True)
    table = {}
    for eval_set in test_sets.values():
        labels = eval_set.frames.labels
        for name, method in methods.items():
            after = method.score(eval_set.frames)
            before = uncalibrated(method)(eval_set.frames)
            row = {'map': method.model.calibration.kind}
            for when, risks in (('before', before), ('after', after)):
                row[f'ece10_{when}'] = metrics.expected_calibration_error(labels, risks, 10)
                row[f'ece15_{when}'] = metrics.expected_calibration_error(labels, risks, 15)
                if 0 < labels.sum() < labels.size:
                    row[f'auroc_{when}'] = metrics.auroc(labels, risks)
                slug = name.lower().replace('-', '')
                plots.reliability_diagram(
                    labels, risks, plot_dir / f'reliability_{slug}_{eval_set.name}_{when}.png',
                    title=f'{name}, {eval_set.name} test, {when} calibration')
            table.setdefault(eval_set.name, {})[name] = row
    return table


def threshold_modes(record, scores, test_sets):
    """Return {mode: threshold, budget and frame-level test figures} for RiskMonitor.

    scores: {set name: calibrated risks of that test set}. Modes the validation frames cannot
    support carry 'refused' with the reason.
    """
    out = {}
    for mode, budgets in MODE_BUDGETS.items():
        try:
            t = thresholds.threshold_for(record, mode, **budgets)
        except thresholds.ThresholdError as err:
            out[mode] = {'refused': str(err), **budgets}
            continue
        row = {'threshold': t, **budgets}
        for name, eval_set in test_sets.items():
            labels, risks = eval_set.frames.labels, scores[name]
            alarms = risks >= t
            row[f'{name}_alarm_rate'] = float(alarms.mean())
            row[f'{name}_false_alarm_rate'] = float(alarms[~labels].mean()) if (
                ~labels).any() else None
            row[f'{name}_miss_rate'] = float((~alarms[labels]).mean()) if labels.any() else None
        out[mode] = row
    return out


def kinds_of(frames_):
    """Return each frame's scenario type (array of str)."""
    return np.asarray(frames_.scenario_type)


def shift_study(train_method, train_set, val_set, test_sets, reference, settings,
                held_out=HELD_OUT_KIND):
    """Train without `held_out` scenes; return the shift signals' AUROC and the AP drop.

    train_method: paper.train_method; reference: the RiskMonitor trained on every kind.
    """
    keep_train = np.flatnonzero(kinds_of(train_set.frames) != held_out)
    keep_val = np.flatnonzero(kinds_of(val_set.frames) != held_out)
    method, _ = train_method(
        'RiskMonitor without ' + held_out,
        dataclasses.replace(train_set, frames=train_set.frames.subset(keep_train)),
        dataclasses.replace(val_set, frames=val_set.frames.subset(keep_val)), settings)
    fitted = method.fitted
    frames_ = [s.frames for s in test_sets.values()]
    ood = np.concatenate([kinds_of(f) == held_out for f in frames_])
    labels = np.concatenate([f.labels for f in frames_])
    token_score = np.concatenate([fitted.shift.score(shift.frame_features(f.tokens))
                                  for f in frames_])
    members = np.concatenate([training.score_folded(method.scoring_model, f.tokens)[1]
                              for f in frames_], axis=1)
    spread = members.std(axis=0)
    risk = np.concatenate([method.score(f) for f in frames_])
    full_risk = np.concatenate([reference.score(f) for f in frames_])
    result = {'held_out_kind': held_out, 'test_frames': int(ood.size),
              'held_out_frames': int(ood.sum()),
              'token_distance_auroc': metrics.auroc(ood, token_score) if 0 < ood.sum() < ood.size
              else None,
              'member_spread_auroc': metrics.auroc(ood, spread) if 0 < ood.sum() < ood.size
              else None,
              'warn_rate_in_distribution': float(np.mean(token_score[~ood]
                                                         > fitted.shift.threshold)),
              'warn_rate_held_out': float(np.mean(token_score[ood] > fitted.shift.threshold))
              if ood.any() else None}
    held = labels[ood]
    if 0 < held.sum() < held.size:
        result['held_out_ap_without_kind'] = metrics.average_precision(held, risk[ood])
        result['held_out_ap_with_kind'] = metrics.average_precision(held, full_risk[ood])
    return result
