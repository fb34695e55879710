"""Steps that several verbs share: loading bags with a progress bar, reporting losses, memory."""
import sys

from tqdm import tqdm

from riskmonitor_ros import bag, cluster, dataset
from riskmonitor_ros.brake import SEQUENCE_GAP_S


def load_bags(paths, d=None, n_modes=None, sequence_gap_s=SEQUENCE_GAP_S, bf16=False, quiet=False,
              allow_truncated=False):
    """Load token bags into a TokenDataset, with a progress bar and a report of skipped frames."""
    expected = sum(bag.read_info(p, allow_truncated).message_counts.get(bag.PLAN_TOKEN_TOPIC, 0)
                   for p in paths)
    reports = []
    with tqdm(total=expected, desc='read bags', unit='frame', disable=quiet,
              leave=False) as progress:
        data = dataset.load_dataset(paths, d=d, n_modes=n_modes, sequence_gap_s=sequence_gap_s,
                                    bf16=bf16, progress=progress, reports=reports,
                                    allow_truncated=allow_truncated)
    for path, report in zip(paths, reports):
        warn_read_report(path, report)
    return data


def add_ray_argument(parser, work):
    """Declare --ray [ADDRESS]: `work` runs as tasks on a Ray cluster (cluster.RayCluster)."""
    parser.add_argument(
        '--ray', nargs='?', const=cluster.AUTO, default=None, metavar='ADDRESS',
        help=f'{work} on a Ray cluster (the cluster extra) instead of local worker processes, '
             "one CPU a task. ADDRESS: a cluster's (ray://head:10001, head:6379), or auto (the "
             "default): RAY_ADDRESS's, else the latest `ray start` on this machine's, else a new "
             'one here. Files are read by their paths on every node (docs/scale.md). Put it '
             'after the positional arguments')


def workers_of(args):
    """Return the workers of a verb with --ray and --workers: a RayCluster, or a count."""
    if getattr(args, 'ray', None) is not None:
        return cluster.RayCluster(args.ray)
    return args.workers


# glibc's mallopt parameters (malloc.h)


def warn_read_report(path, report):
    """Print a warning line for a truncated bag and for frames skipped as incomplete."""
    if report.truncated:
        print(f'warning: {report.truncation_error}; used the {report.frames} frames before '
              'the cut', file=sys.stderr)
    if report.incomplete_frames:
        missing = ', '.join(f'{t}: {n}' for t, n in sorted(report.missing.items()))
        print(f'warning: {path}: {report.incomplete_frames} incomplete frames not used '
              f'(missing {missing})', file=sys.stderr)


def format_metrics(report):
    """Return the paper's metrics as one aligned block of text, in percent."""
    lines = [f'frames {report["frames"]}, collision frames {report["positives"]} '
             f'({100 * report["positive_rate"]:.1f} %)']
    keys = ('auroc', 'ap', 'pr30', 'pr50', 'pr70', 'pr100', 'ece', 'recall_at_fpr5')
    present = [k for k in keys if k in report]
    lines.append('  '.join(f'{k.upper():>8}' for k in present))
    lines.append('  '.join(f'{100 * report[k]:8.1f}' for k in present))
    if 'auroc' not in report:
        lines.append('(AUROC, AP and Pr@recall need both collision and non-collision frames)')
    return '\n'.join(lines)


def add_truncated_argument(parser):
    """Declare --allow-truncated."""
    parser.add_argument('--allow-truncated', action='store_true',
                        help='use the frames before the cut of a bag whose writer was killed '
                             '(reported), instead of refusing it')
