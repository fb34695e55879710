"""riskmonitor score: per-frame risk and brake decisions of token bags, offline, with plots."""
from dataclasses import asdict
import json
import os
from pathlib import Path
import sys
import time

import numpy as np
import torch
from tqdm import tqdm

from riskmonitor_ros import bag, checkpoint, plots, scoring, scoring_pool, training
from riskmonitor_ros.brake import BrakeSettings
from riskmonitor_ros.cli import args as argtypes
from riskmonitor_ros.allocator import keep_freed_memory
from riskmonitor_ros.cli.common import add_truncated_argument, warn_read_report

HELP = ('Score token bags offline: per-frame risk and brake decisions (CSV), a summary with '
        'metrics where the bags have labels, and plots.')
METRIC_COLUMNS = ('auroc', 'ap', 'pr30', 'pr50', 'pr70', 'pr100')


def add_arguments(parser):
    """Declare the verb's arguments."""
    parser.add_argument('checkpoint', type=argtypes.existing_path, metavar='CKPT',
                        help='checkpoint written by riskmonitor train')
    parser.add_argument('bags', nargs='+', type=argtypes.existing_path, metavar='BAG',
                        help='token bags, labelled (with /planner/collision_loss) or not')
    parser.add_argument('--out', type=Path, default=Path('riskmonitor_score'), metavar='DIR',
                        help='directory for frames.csv, summary.json and the plots')
    brake = parser.add_argument_group(
        'brake policy', 'the node\'s policy and defaults; it restarts at every sequence')
    brake.add_argument('--threshold', type=argtypes.probability, default=None,
                       help="brake at risk >= this (default: the checkpoint's threshold)")
    brake.add_argument('--hysteresis', type=argtypes.non_negative_float,
                       default=BrakeSettings.hysteresis,
                       help='release under threshold - hysteresis')
    brake.add_argument('--engage-frames', type=argtypes.positive_int,
                       default=BrakeSettings.engage_frames,
                       help='consecutive frames at or over the threshold before braking')
    brake.add_argument('--min-hold-s', type=argtypes.non_negative_float,
                       default=BrakeSettings.min_hold_s,
                       help='shortest brake, seconds of frame stamps')
    brake.add_argument('--sequence-gap-s', type=argtypes.positive_float, default=1.0,
                       help='a stamp gap longer than this starts a new sequence')
    parser.add_argument('--bag-out', action='store_true',
                        help='also write DIR/<bag>_scores/, a rosbag2 MCAP bag of '
                             f'{scoring.RISK_TOPIC} and {scoring.BRAKE_TOPIC} at the frame '
                             'stamps')
    parser.add_argument('--no-plots', action='store_true', help='skip the PNG plots')
    parser.add_argument('--precision', choices=training.PRECISIONS, default='auto',
                        help='auto = bf16 where the CPU has native bf16, else fp32, as the '
                             'node\'s precision parameter (bf16 risks within ~1e-3 of fp32)')
    parser.add_argument('--batch-size', type=argtypes.positive_int, default=64,
                        help='frames per forward pass')
    parser.add_argument('--threads', type=int, default=0,
                        help='torch CPU threads, 0 = one per core less the bag reader\'s')
    parser.add_argument('--workers', type=int, default=0, metavar='N',
                        help='worker processes, one core each, that read and score parts of '
                             'the bags; 0 = one per core; 1 = this process alone (CPU only)')
    parser.add_argument('--device', default='cpu', help='torch device, e.g. cpu or cuda')
    parser.add_argument('--quiet', action='store_true', help='no progress bar')
    add_truncated_argument(parser)


def bag_names(results):
    """Return a distinct file-name stem per bag."""
    names, seen = [], {}
    for r in results:
        stem = r.path.stem if r.path.suffix == '.mcap' else r.path.name
        seen[stem] = seen.get(stem, 0) + 1
        names.append(stem if seen[stem] == 1 else f'{stem}_{seen[stem]}')
    return names


def _pct(stats, key):
    value = stats.get('metrics', {}).get(key)
    return '-' if value is None else f'{100 * value:.1f}'


def format_table(summary, names):
    """Return the per-bag summary table, metrics in percent."""
    header = (f'{"bag":<24} {"frames":>7} {"seqs":>5} {"alarms":>7} {"events":>6} '
              f'{"collide":>7}' + ''.join(f' {k.upper():>6}' for k in METRIC_COLUMNS))
    rows = [header]
    for name, stats in [*zip(names, summary['bags']), ('all', summary['all'])]:
        collide = stats.get('collision_frames', '-')
        rows.append(f'{name[:24]:<24} {stats["frames"]:>7} {stats["sequences"]:>5} '
                    f'{stats["alarms"]:>7} {stats["brake_events"]:>6} {collide:>7}'
                    + ''.join(f' {_pct(stats, k):>6}' for k in METRIC_COLUMNS))
    return '\n'.join(rows)


def _subtitle(stats):
    text = (f'{stats["frames"]} frames, {stats["sequences"]} sequences, {stats["alarms"]} '
            f'frames braked in {stats["brake_events"]} brake events')
    if 'auroc' in stats.get('metrics', {}):
        text += f'; AUROC {_pct(stats, "auroc")} %, AP {_pct(stats, "ap")} %'
    return text


def write_plots(results, names, summary, settings, out):
    """Write the risk timelines, PR and ROC curves and reliability diagram; return the paths."""
    written = [plots.risk_timeline(r, settings, out / f'risk_{name}.png', name, _subtitle(s))
               for r, name, s in zip(results, names, summary['bags'])]
    labelled = [(name, r.labels, r.risk) for r, name in zip(results, names) if r.labelled]
    if not labelled:
        return written
    curves = [('all', np.concatenate([c[1] for c in labelled]),
               np.concatenate([c[2] for c in labelled]))]
    if len(labelled) > 1:
        curves += labelled[:8]
    both = [c for c in curves if 0 < c[1].sum() < c[1].size]
    if both:
        written.append(plots.pr_curve(both, settings.threshold, out / 'pr.png'))
        written.append(plots.roc_curve(both, settings.threshold, out / 'roc.png'))
    written.append(plots.reliability_diagram(curves[0][1], curves[0][2],
                                             out / 'reliability.png'))
    return written


def main(args):
    """Run the verb; return the exit code."""
    model, record = checkpoint.load_checkpoint(args.checkpoint, args.device)
    try:
        settings = BrakeSettings(
            threshold=record.threshold if args.threshold is None else args.threshold,
            hysteresis=args.hysteresis, engage_frames=args.engage_frames,
            min_hold_s=args.min_hold_s)
    except ValueError as err:
        print(f'riskmonitor score: error: {err}', file=sys.stderr)
        return 1
    # One core reads and decompresses the bag while the others run the model.
    torch.set_num_threads(args.threads or max(1, (os.cpu_count() or 2) - 1))
    keep_freed_memory()
    precision = training.resolve_precision(args.precision, args.device)
    total = sum(bag.read_info(p, True).message_counts.get(bag.PLAN_TOKEN_TOPIC, 0)
                for p in args.bags)
    workers = args.workers or (os.cpu_count() or 1)
    started = time.monotonic()
    with tqdm(total=total, desc='score', unit='frame', disable=args.quiet,
              leave=False) as progress:
        results = scoring_pool.score_bags(
            model, args.bags, settings, args.batch_size, precision, args.device,
            args.sequence_gap_s, args.allow_truncated, progress, workers)
    for path, result in zip(args.bags, results):
        warn_read_report(path, result.report)
    elapsed_s = time.monotonic() - started
    args.out.mkdir(parents=True, exist_ok=True)
    names = bag_names(results)
    scoring.write_csv(results, args.out / 'frames.csv')
    summary = scoring.summarize(results)
    summary.update(
        checkpoint=str(args.checkpoint), model=model.cfg.model, members=model.cfg.n_members,
        brake={**asdict(settings), 'threshold_from': 'checkpoint' if args.threshold is None
               else '--threshold', 'sequence_gap_s': args.sequence_gap_s},
        precision=precision, seconds=elapsed_s)
    if args.bag_out:
        custom = {'riskmonitor.checkpoint': Path(args.checkpoint).name,
                  'riskmonitor.threshold': repr(settings.threshold)}
        summary['bags_out'] = [str(scoring.write_results_bag(
            r, args.out / f'{name}_scores', {**custom, 'riskmonitor.source': str(r.path)}))
            for r, name in zip(results, names)]
    summary['plots'] = [] if args.no_plots else [
        str(p) for p in write_plots(results, names, summary, settings, args.out)]
    (args.out / 'summary.json').write_text(json.dumps(summary, indent=2) + '\n')
    frames = summary['all']['frames']
    print(f'{args.checkpoint}: {model.cfg.model} x{model.cfg.n_members}, {precision}; '
          f'{frames} frames in {elapsed_s:.1f} s ({frames / elapsed_s:.0f} frames/s)')
    print(format_table(summary, names))
    print(f'brake: threshold {settings.threshold:.3f} ({summary["brake"]["threshold_from"]}), '
          f'hysteresis {settings.hysteresis}, engage after {settings.engage_frames} frame(s), '
          f'hold >= {settings.min_hold_s} s; restarted at every sequence')
    print(f'wrote {args.out}/: frames.csv, summary.json, {len(summary["plots"])} plots'
          + (f', {len(results)} bag(s) *_scores' if args.bag_out else ''))
    return 0
