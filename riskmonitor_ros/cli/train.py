"""riskmonitor train: fit a bagged RiskMonitor or LP-FCN ensemble on token bags."""
from pathlib import Path
import sys

import numpy as np

from riskmonitor_ros import checkpoint, dataset, metrics, training
from riskmonitor_ros.cli import args as argtypes
from riskmonitor_ros.cli.common import add_truncated_argument, format_metrics, load_bags
from riskmonitor_ros.model import INPUTS, MODEL_KINDS, ModelConfig

HELP = 'Train a bagged ensemble on token bags and write a checkpoint.'


def ensemble_size(text):
    """Parse a positive ensemble size or 'auto'."""
    return text if text == 'auto' else argtypes.positive_int(text)


def focal_alpha(text):
    """Parse 'auto' or a fixed focal alpha in (0, 1)."""
    return None if text == 'auto' else argtypes.open_unit_interval(text)


def add_arguments(parser):
    """Declare the verb's arguments."""
    parser.add_argument('bags', nargs='+', type=argtypes.existing_path, metavar='BAG',
                        help='token bags (rosbag2 MCAP directories or .mcap files)')
    parser.add_argument('--out', required=True, type=Path, help='checkpoint to write')
    parser.add_argument('--overwrite', action='store_true', help='replace an existing --out')
    parser.add_argument('--model', choices=MODEL_KINDS, default='riskmonitor',
                        help='riskmonitor (plan + motion tokens) or lpfcn (plan token only)')
    parser.add_argument('--inputs', choices=INPUTS, default=INPUTS[0],
                        help='tokens a riskmonitor model reads (the feature ablation)')
    parser.add_argument('--ensemble', type=ensemble_size, default=4,
                        help="bagging ensemble size N, or 'auto' to choose N on validation AP "
                             f'among {training.ENSEMBLE_CANDIDATES}')
    parser.add_argument('--epochs', type=argtypes.positive_int, default=20,
                        help='passes over the largest bag')
    parser.add_argument('--lr', type=argtypes.positive_float, default=1e-3,
                        help='Adam learning rate')
    parser.add_argument('--batch-size', type=argtypes.positive_int, default=128,
                        help='frames per member and step')
    parser.add_argument('--focal-alpha', type=focal_alpha, default=None, metavar='auto|A',
                        help='focal class weight; auto = |Q| / (N|P| + |Q|) per bag')
    parser.add_argument('--focal-gamma', type=argtypes.non_negative_float, default=2.0,
                        help='focal loss focusing parameter')
    parser.add_argument('--mixup-alpha', type=argtypes.non_negative_float, default=1.0,
                        help='Beta(a, a) mixup strength; 0 disables mixup')
    parser.add_argument('--layers', type=argtypes.positive_int, default=1,
                        help='cross-attention decoder layers')
    parser.add_argument('--val-split', type=argtypes.fraction, default=0.2,
                        help='share of frames, as whole sequences, held out for validation')
    parser.add_argument('--sequence-gap-s', type=argtypes.positive_float, default=1.0,
                        help='a stamp gap longer than this starts a new sequence (drive)')
    parser.add_argument('--n-modes', type=argtypes.positive_int, default=None,
                        help="N_m; default: the bags' riskmonitor.n_modes record")
    parser.add_argument('--seed', type=int, default=0,
                        help='seed of the split, bagging, mixup and initialisation')
    parser.add_argument('--precision', choices=training.PRECISIONS, default='auto',
                        help='training arithmetic; auto = bf16 autocast where the CPU has it')
    parser.add_argument('--weights-dtype', choices=sorted(checkpoint.WEIGHTS_DTYPES),
                        default='float32',
                        help='storage type of the checkpoint weights (half types halve the file; '
                             'loading upcasts to float32)')
    parser.add_argument('--device', default='cpu', help='torch device, e.g. cpu or cuda')
    parser.add_argument('--quiet', action='store_true', help='no progress bars')
    add_truncated_argument(parser)


def _fit(data, train_idx, val_idx, cfg, settings, args):
    model, log = training.train_ensemble(data, train_idx, cfg, settings, args.device,
                                         progress=not args.quiet)
    risks, _ = training.score_dataset(model, data, val_idx, device=args.device)
    labels = data.labels[val_idx]
    report = metrics.classification_report(labels, risks) if val_idx.size else {}
    return model, log, risks, labels, report


def main(args):
    """Run the verb; return the exit code."""
    if args.out.exists() and not args.overwrite:
        raise FileExistsError(f'{args.out} exists; pass --overwrite to replace it')
    precision = training.resolve_precision(args.precision, args.device)
    data = load_bags(args.bags, n_modes=args.n_modes, sequence_gap_s=args.sequence_gap_s,
                     bf16=precision == 'bf16', quiet=args.quiet,
                     allow_truncated=args.allow_truncated)
    train_idx, val_idx = dataset.split_by_sequence(data, args.val_split,
                                                   np.random.default_rng(args.seed))
    n_pos = int(data.labels[train_idx].sum())
    print(f'{len(data)} frames in {np.unique(data.sequence).size} sequences: train '
          f'{train_idx.size} ({n_pos} collision), validation {val_idx.size} '
          f'({int(data.labels[val_idx].sum())} collision)')
    if n_pos == 0:
        print('error: the training split has no collision frame (collision_loss > 0)',
              file=sys.stderr)
        return 1
    settings = training.TrainSettings(
        epochs=args.epochs, lr=args.lr, batch_size=args.batch_size,
        focal_gamma=args.focal_gamma, focal_alpha=args.focal_alpha,
        mixup_alpha=args.mixup_alpha, seed=args.seed, precision=precision)
    val_has_both = 0 < data.labels[val_idx].sum() < val_idx.size
    selection = {}
    if args.ensemble == 'auto':
        if not val_has_both:
            print('error: --ensemble auto needs a validation split with both classes',
                  file=sys.stderr)
            return 1
        n_neg = train_idx.size - n_pos
        for n in (n for n in training.ENSEMBLE_CANDIDATES if n <= n_neg):
            cfg = ModelConfig(model=args.model, d=data.d, n_modes=data.n_modes, n_members=n,
                              n_layers=args.layers, inputs=args.inputs)
            *_, report = _fit(data, train_idx, val_idx, cfg, settings, args)
            selection[n] = report['ap']
            print(f'  ensemble {n:2d}: validation AP {100 * report["ap"]:.1f} %')
        n_members = max(selection, key=selection.get)
    else:
        n_members = args.ensemble
    cfg = ModelConfig(model=args.model, d=data.d, n_modes=data.n_modes, n_members=n_members,
                      n_layers=args.layers, inputs=args.inputs)
    model, log, risks, labels, report = _fit(data, train_idx, val_idx, cfg, settings, args)
    threshold = training.choose_threshold(labels, risks)
    info = {
        'planner_tokens': {'d': data.d, 'n_modes': data.n_modes},
        'data': {**dataset.describe(data), 'bags': [Path(p).name for p in data.bag_paths],
                 'train_frames': int(train_idx.size), 'val_frames': int(val_idx.size)},
        'validation': report,
        'threshold_rule': 'max F1 on validation' if val_has_both else 'default 0.5',
        'settings': settings.to_dict(),
        'training': log,
        'ensemble_selection_val_ap': {str(k): v for k, v in selection.items()},
    }
    checkpoint.save_checkpoint(args.out, model, threshold, info, args.weights_dtype)
    print(f'wrote {args.out}: {cfg.model}, {cfg.n_members} members, threshold {threshold:.3f}')
    if report:
        print('validation:\n' + format_metrics(report))
    return 0
