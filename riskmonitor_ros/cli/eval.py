"""riskmonitor eval: the paper's metrics of a checkpoint on labelled token bags."""
import csv
import json
from pathlib import Path

from riskmonitor_ros import checkpoint, recipe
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


def main(args):
    """Run the verb; return the exit code."""
    model, record = checkpoint.load_checkpoint(args.checkpoint, args.device)
    cfg = model.cfg
    data = load_bags(args.bags, d=cfg.d, n_modes=cfg.n_modes, quiet=args.quiet,
                     allow_truncated=args.allow_truncated)
    report, risks = recipe.evaluate(model, record.threshold, data, args.batch_size, args.device,
                                    progress=not args.quiet)
    print(f'{args.checkpoint}: {cfg.model}, {cfg.n_members} members')
    print(format_metrics(report))
    print(f'alarms at threshold {record.threshold:.3f}: {report["alarms"]}')
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(report, indent=2, sort_keys=True) + '\n')
    if args.predictions:
        args.predictions.parent.mkdir(parents=True, exist_ok=True)
        with open(args.predictions, 'w', newline='') as f:
            writer = csv.writer(f)
            writer.writerow(['bag', 'stamp_ns', 'label', 'risk'])
            for b, stamp, label, risk in zip(data.bag_index, data.stamp_ns, data.labels, risks):
                writer.writerow([data.bag_paths[b], int(stamp), int(label), f'{risk:.6f}'])
    return 0
