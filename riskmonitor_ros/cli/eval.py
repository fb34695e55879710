"""riskmonitor eval: the paper's metrics of a checkpoint on labelled token bags."""
import csv
import json
from pathlib import Path

import numpy as np

from riskmonitor_ros import checkpoint, dataset, metrics, recipe, thresholds, training
from riskmonitor_ros.cli import args as argtypes
from riskmonitor_ros.cli.common import add_truncated_argument, format_metrics, load_bags

HELP = 'Evaluate a checkpoint on token bags: AUROC, AP, Pr30/50/70/100, ECE.'


def add_arguments(parser):
    """Declare the verb's arguments."""
    parser.add_argument('checkpoint', type=argtypes.existing_path, metavar='CKPT',
                        help='checkpoint written by riskmonitor train')
    parser.add_argument('bags', nargs='+', type=argtypes.existing_path, metavar='BAG',
                        help='labelled token bags')
    parser.add_argument('--json', type=Path, metavar='OUT', help='write the metrics as JSON')
    parser.add_argument('--predictions', type=Path, metavar='OUT.csv',
                        help='write one row per frame: bag, stamp_ns, label, risk')
    parser.add_argument('--batch-size', type=argtypes.positive_int, default=256,
                        help='frames per forward pass')
    parser.add_argument('--device', default='cpu', help='torch device, e.g. cpu or cuda')
    parser.add_argument('--quiet', action='store_true', help='no progress bars')
    add_truncated_argument(parser)


def mode_report(record, labels, risks):
    """Return {mode: threshold, false-alarm and miss rates} at the default budgets."""
    out = {}
    for mode in thresholds.MODES:
        try:
            t = thresholds.checkpoint_threshold(record, mode)
        except thresholds.ThresholdError as err:
            out[mode] = {'refused': str(err)}
            continue
        alarms = risks >= t
        out[mode] = {'threshold': t,
                     'false_alarm_rate': float(alarms[~labels].mean()) if (~labels).any()
                     else 0.0,
                     'miss_rate': float((~alarms[labels]).mean()) if labels.any() else 0.0}
    return out


def horizon_report(model, data, batch_size=256, device='cpu'):
    """Return AUROC per time-to-collision horizon of the frames that carry per-step losses."""
    index = np.flatnonzero(data.has_loss_steps)
    if not index.size:
        return []
    risks = training.score_horizons(model, data, index, batch_size, device)[0]
    labels = dataset.horizon_labels(data, model.cfg.horizon_steps, index)
    rows = []
    for h, seconds in enumerate(model.cfg.horizon_s):
        y = labels[:, h]
        rows.append({'seconds': seconds, 'frames': int(y.size), 'positives': int(y.sum()),
                     'auroc': metrics.auroc(y, risks[:, h]) if 0 < y.sum() < y.size
                     else None})
    return rows


def main(args):
    """Run the verb; return the exit code."""
    model, record = checkpoint.load_checkpoint(args.checkpoint, args.device)
    cfg = model.cfg
    data = load_bags(args.bags, d=cfg.d, n_modes=cfg.n_modes, quiet=args.quiet,
                     allow_truncated=args.allow_truncated)
    report, risks = recipe.evaluate(model, record.threshold, data, args.batch_size, args.device,
                                    progress=not args.quiet)
    calibrated = 'calibrated' if record.calibration else 'uncalibrated (an older checkpoint)'
    print(f'{args.checkpoint}: {cfg.model}, {cfg.n_members} members, {calibrated} risks')
    print(format_metrics(report))
    print(f'alarms at threshold {record.threshold:.3f}: {report["alarms"]}')
    report['threshold_modes'] = mode_report(record, data.labels, risks)
    for mode, row in report['threshold_modes'].items():
        if 'refused' in row:
            print(f'  {mode}: {row["refused"]}')
        else:
            print(f'  {mode} threshold {row["threshold"]:.3f}: alarms on '
                  f'{100 * row["false_alarm_rate"]:.1f} % of safe frames, '
                  f'{100 * row["miss_rate"]:.1f} % of collision frames missed')
    if cfg.horizon_steps:
        report['horizons'] = horizon_report(model, data, args.batch_size, args.device)
        for row in report['horizons']:
            auroc = '–' if row['auroc'] is None else f'{100 * row["auroc"]:.1f} %'
            print(f'  collision within {row["seconds"]:g} s: {row["positives"]} of '
                  f'{row["frames"]} frames, AUROC {auroc}')
    fused = None
    if record.fusion is not None:  # the node's fused risk, from the bags' geometry topics
        report['fused'], fused = recipe.evaluate_fusion(record.fusion, risks, data)
        print("fused with the planner's geometry (the node's ~/risk when it receives it):")
        print(format_metrics(report['fused']))
        print(f'alarms at fused_threshold {record.fusion.threshold:.3f}: '
              f'{report["fused"]["alarms"]}')
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(report, indent=2, sort_keys=True) + '\n')
    if args.predictions:
        args.predictions.parent.mkdir(parents=True, exist_ok=True)
        with open(args.predictions, 'w', newline='') as f:
            writer = csv.writer(f)
            writer.writerow(['bag', 'stamp_ns', 'label', 'risk']
                            + ([] if fused is None else ['fused_risk']))
            for i, (b, stamp, label, risk) in enumerate(zip(data.bag_index, data.stamp_ns,
                                                            data.labels, risks)):
                writer.writerow([data.bag_paths[b], int(stamp), int(label), f'{risk:.6f}']
                                + ([] if fused is None else [f'{fused[i]:.6f}']))
    return 0
