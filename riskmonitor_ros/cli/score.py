"""riskmonitor score: per-frame risk and brake decisions of token bags, offline, with plots."""
from dataclasses import asdict
import json
import os
from pathlib import Path
import sys
import time

import torch
from tqdm import tqdm

from riskmonitor_ros import (bag, bag_scoring, checkpoint, fused_scoring, fusion, inference,
                             onnx_model, scoring_workers, thresholds)
from riskmonitor_ros.frame_scorer import BACKENDS, is_onnx, PRECISIONS
from riskmonitor_ros.score_report import bag_names, format_inputs, format_table, write_plots
from riskmonitor_ros.brake import BrakeSettings, with_threshold
from riskmonitor_ros.cli import args as argtypes
from riskmonitor_ros.allocator import keep_freed_memory
from riskmonitor_ros.cli.common import (add_ray_argument, add_truncated_argument,
                                        warn_read_report, workers_of)
from riskmonitor_ros.extras import missing_extra

HELP = ('Score token bags offline: per-frame risk and brake decisions (CSV), a summary with '
        'metrics where the bags have labels, and plots.')


def add_arguments(parser):
    """Declare the verb's arguments."""
    parser.add_argument('checkpoint', type=argtypes.existing_path, metavar='CKPT',
                        help='checkpoint written by riskmonitor train, or its ONNX export '
                             '(riskmonitor export; --backend onnxruntime)')
    parser.add_argument('bags', nargs='+', metavar='BAG',
                        help='token bags, labelled (with /planner/collision_loss) or not: a bag '
                             '(directory or .mcap file), a directory tree of bags, or a quoted '
                             "glob ('drives/2026-*/**')")
    parser.add_argument('--out', type=Path, default=Path('riskmonitor_score'), metavar='DIR',
                        help='directory for frames.csv, summary.json and the plots')
    brake = parser.add_argument_group(
        'brake policy', 'the node\'s policy and defaults; it restarts at every sequence')
    brake.add_argument('--threshold', type=argtypes.probability, default=None,
                       help='brake at risk >= this (default: from --threshold-mode)')
    brake.add_argument('--threshold-mode', choices=thresholds.MODES, default='max_f1',
                       help="the default threshold from the checkpoint's validation frames, as "
                            "the node's threshold_mode")
    brake.add_argument('--false-alarm-budget', type=argtypes.fraction,
                       default=thresholds.DEFAULT_FALSE_ALARM_BUDGET,
                       help='false_alarm mode: largest share of safe frames over the threshold')
    brake.add_argument('--miss-budget', type=argtypes.open_unit_interval,
                       default=thresholds.DEFAULT_MISS_BUDGET,
                       help='miss mode: bound on the expected share of collision frames missed')
    brake.add_argument('--hysteresis', type=argtypes.non_negative_float,
                       default=BrakeSettings.hysteresis,
                       help='release under threshold * (1 - hysteresis), in [0, 1)')
    brake.add_argument('--engage-frames', type=argtypes.positive_int,
                       default=BrakeSettings.engage_frames,
                       help='consecutive frames at or over the threshold before braking')
    brake.add_argument('--min-hold-s', type=argtypes.non_negative_float,
                       default=BrakeSettings.min_hold_s,
                       help='shortest brake, seconds of frame stamps')
    brake.add_argument('--sequence-gap-s', type=argtypes.positive_float,
                       default=BrakeSettings.sequence_gap_s,
                       help='a stamp gap longer than this (or a stamp going back) starts a new '
                            "sequence, where the policy restarts (the node's sequence_gap_s)")
    parser.add_argument('--geometry', choices=fusion.GEOMETRY_INPUTS, default='auto',
                        help="for a checkpoint with a fused monitor (train --fuse-geometry), the "
                             "planner's geometry topics (" + ', '.join(bag.PREDICTION_TOPICS)
                             + '): auto fuses each frame that has them and scores the others by '
                             'the tokens alone (frames.csv: inputs), required refuses a bag with '
                             'a frame without them, off scores by the tokens alone; the node\'s '
                             'geometry_inputs')
    parser.add_argument('--bag-out', action='store_true',
                        help='also write DIR/<bag>_scores/, a rosbag2 MCAP bag of '
                             f'{bag_scoring.RISK_TOPIC} and {bag_scoring.BRAKE_TOPIC} at the '
                             'frame stamps')
    parser.add_argument('--scene', action='store_true',
                        help=f'with --bag-out, also {bag_scoring.SCENE_TOPIC}: the ego\'s plan '
                             "and the perceived agents from the bag's geometry topics as "
                             'visualization_msgs/MarkerArray, for Foxglove\'s 3D panel')
    parser.add_argument('--no-plots', action='store_true', help='skip the PNG plots')
    parser.add_argument('--backend', choices=BACKENDS, default='torch',
                        help="torch, or onnxruntime (the onnx extra): the node's backend "
                             'parameter; a .safetensors checkpoint is exported in memory first')
    parser.add_argument('--precision', choices=PRECISIONS, default='auto',
                        help='torch: fp32 or bf16 (auto: bf16 where the CPU has native bf16; '
                             'bf16 risks within about 6e-3 of fp32); onnxruntime: fp32 or int8 '
                             "(auto: the export's own)")
    parser.add_argument('--batch-size', type=argtypes.positive_int, default=64,
                        help='frames per forward pass')
    parser.add_argument('--threads', type=int, default=0,
                        help='torch CPU threads, 0 = one per core less the bag reader\'s')
    parser.add_argument('--workers', type=int, default=0, metavar='N',
                        help='worker processes, one core each, that read and score parts of '
                             'the bags; 0 = one per core; 1 = this process alone (CPU only)')
    add_ray_argument(parser, 'score, the bags cut in parts,')
    parser.add_argument('--device', default='cpu', help='torch device, e.g. cpu or cuda')
    parser.add_argument('--quiet', action='store_true', help='no progress bar')
    add_truncated_argument(parser)


def main(args):
    """Run the verb; return the exit code."""
    if args.scene and not args.bag_out:
        print('riskmonitor score: error: --scene writes into the --bag-out bags: pass both',
              file=sys.stderr)
        return 1
    args.bags = [b for spec in args.bags for b in bag.find_bags(spec)]
    if args.backend == 'torch':
        if is_onnx(args.checkpoint):
            raise checkpoint.CheckpointError(f'{args.checkpoint}: an ONNX export runs under '
                                             '--backend onnxruntime')
        if args.precision == 'int8':
            print('riskmonitor score: error: --precision int8 runs under --backend onnxruntime',
                  file=sys.stderr)
            return 1
        model, record = checkpoint.load_checkpoint(args.checkpoint, args.device)
        precision = inference.resolve_precision(args.precision, args.device)
    else:
        if args.precision == 'bf16':
            print('riskmonitor score: error: --precision bf16 runs under --backend torch',
                  file=sys.stderr)
            return 1
        try:
            model = onnx_model.OnnxExport.load(args.checkpoint, args.precision)
        except ModuleNotFoundError as err:
            raise missing_extra('onnx', '--backend onnxruntime', err) from None
        record, precision = model.record, model.precision
    try:
        mode_threshold = thresholds.checkpoint_threshold(
            record, args.threshold_mode, args.false_alarm_budget, args.miss_budget)
        settings = with_threshold(mode_threshold, args.threshold, BrakeSettings(
            hysteresis=args.hysteresis, engage_frames=args.engage_frames,
            min_hold_s=args.min_hold_s, sequence_gap_s=args.sequence_gap_s))
        geometry = _geometry_inputs(args, record, model.cfg.n_modes)
    except ValueError as err:
        print(f'riskmonitor score: error: {err}', file=sys.stderr)
        return 1
    # One core reads and decompresses the bag while the others run the model.
    torch.set_num_threads(args.threads or max(1, (os.cpu_count() or 2) - 1))
    keep_freed_memory()
    total = sum(_frames_in(p) for p in args.bags)
    workers = workers_of(args) or (os.cpu_count() or 1)
    started = time.monotonic()
    with tqdm(total=total, desc=f'score {len(args.bags)} bag(s)', unit='frame',
              disable=args.quiet, leave=False) as progress:
        outcomes = scoring_workers.score_bags(
            model, args.bags, settings, args.batch_size,
            precision if args.backend == 'torch' else 'fp32', args.device,
            args.allow_truncated, progress, workers, geometry, keep_going=True)
    elapsed_s = time.monotonic() - started
    # A bag that failed is one line here, and the others are scored (summary.json: failed).
    failed = [{'bag': str(p), 'error': str(r)} for p, r in zip(args.bags, outcomes)
              if isinstance(r, Exception)]
    for failure in failed:
        print(f'riskmonitor score: error: {failure["error"]}', file=sys.stderr)
    results = [r for r in outcomes if not isinstance(r, Exception)]
    if not results:
        return 1
    for result in results:
        warn_read_report(result.path, result.report)
    args.out.mkdir(parents=True, exist_ok=True)
    names = bag_names(results)
    bag_scoring.write_csv(results, args.out / 'frames.csv',
                          None if record.shift is None else record.shift.threshold,
                          model.cfg.horizon_s)
    summary = bag_scoring.summarize(results)
    summary.update(
        checkpoint=str(args.checkpoint), model=model.cfg.model, members=model.cfg.n_members,
        brake={**asdict(settings), 'threshold_from': args.threshold_mode
               if args.threshold is None else '--threshold'},
        calibrated=record.calibration is not None,
        backend=args.backend, precision=precision, seconds=elapsed_s, failed=failed,
        ray=None if args.ray is None else workers.describe())
    if geometry is not None:
        summary['geometry'] = {'inputs': args.geometry, 'fused_threshold': geometry.threshold}
    if args.bag_out:
        custom = {'riskmonitor.checkpoint': Path(args.checkpoint).name,
                  'riskmonitor.threshold': repr(settings.threshold)}
        if geometry is not None:
            custom['riskmonitor.fused_threshold'] = repr(geometry.threshold)
        summary['bags_out'] = [str(bag_scoring.write_results_bag(
            r, args.out / f'{name}_scores', {**custom, 'riskmonitor.source': str(r.path)},
            args.scene, args.allow_truncated)) for r, name in zip(results, names)]
    summary['plots'] = [] if args.no_plots else [
        str(p) for p in write_plots(results, names, summary, settings, args.out,
                                    None if geometry is None else geometry.threshold)]
    (args.out / 'summary.json').write_text(json.dumps(summary, indent=2) + '\n')
    frames = summary['all']['frames']
    print(f'{args.checkpoint}: {model.cfg.model} x{model.cfg.n_members}, {args.backend} '
          f'{precision}; '
          f'{frames} frames in {elapsed_s:.1f} s ({frames / elapsed_s:.0f} frames/s)')
    print(format_table(summary, names))
    print(f'brake: threshold {settings.threshold:.3f} ({summary["brake"]["threshold_from"]}), '
          f'hysteresis {settings.hysteresis}, engage after {settings.engage_frames} frame(s), '
          f'hold >= {settings.min_hold_s} s; restarted at every sequence')
    if geometry is not None:
        print(format_inputs(summary, names, geometry.threshold, args.geometry))
    print(f'wrote {args.out}/: frames.csv, summary.json, {len(summary["plots"])} plots'
          + (f', {len(results)} bag(s) *_scores' if args.bag_out else ''))
    if failed:
        print(f'{len(failed)} of {len(args.bags)} bag(s) failed (the errors above; '
              'summary.json: failed)')
        return 1
    return 0


def _frames_in(path):
    """Return the plan tokens a bag's summary counts (the progress bar's total), 0 for a bag
    that cannot be read: its scoring says why."""
    try:
        return bag.read_info(path, True).message_counts.get(bag.PLAN_TOKEN_TOPIC, 0)
    except bag_scoring.BAG_ERRORS:
        return 0


def _geometry_inputs(args, record, n_modes):
    """Return the fused_scoring.GeometryInputs of --geometry, or None to score the tokens alone.

    --geometry required cannot hold with a checkpoint without a fused monitor (ValueError) or
    a bag without the geometry topics (bag.BagError).
    """
    if args.geometry == 'off' or (record.fusion is None and args.geometry == 'auto'):
        return None
    if record.fusion is None:
        raise ValueError(f'{args.checkpoint}: --geometry required, but the checkpoint has no '
                         'fused monitor (train it with riskmonitor train --fuse-geometry)')
    if args.geometry == 'required':
        for path in args.bags:
            fused_scoring.check_required(path, bag.read_info(path, args.allow_truncated))
    return fused_scoring.GeometryInputs(record.fusion, n_modes, args.geometry == 'required')
