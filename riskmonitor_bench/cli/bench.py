"""riskmonitor bench: reproducible evaluations; `paper` runs the paper's on the benchmark world."""
import json
from pathlib import Path

from riskmonitor_ros.cli import args as argtypes
from riskmonitor_ros.ros_context import TOOL_DOMAINS

HELP = "Run the paper's evaluation (baselines, tables, ablations, closed loop) end to end."


def add_arguments(parser):
    """Declare the sub-subcommands and their arguments."""
    sub = parser.add_subparsers(dest='bench_command', metavar='COMMAND', required=True)
    paper = sub.add_parser(
        'paper', formatter_class=argtypes.HelpFormatter,
        help="the paper's evaluation: open-loop tables, ablations, closed-loop braking",
        description="Generate the benchmark world's bags, train RiskMonitor and LP-FCN, score "
                    'them and the RBD, GMM and MC Dropout baselines with bootstrap intervals, '
                    'run the ablations and the closed-loop braking test (one set through real '
                    'ROS topics), and write results.json, report.md and plots to --out. The full '
                    'run takes 25-40 min on 2 cores with native bf16 (AMX), about 50 min without; '
                    '--quick runs every stage at CI scale (2-3 min).')
    paper.add_argument('--out', type=Path, required=True, help='output directory')
    paper.add_argument('--quick', action='store_true',
                       help='tiny sizes: checks the whole chain, figures not meaningful')
    paper.add_argument('--seed', type=int, default=0, help='seed of every stage')
    paper.add_argument('--workers', type=argtypes.positive_int, default=2,
                       help='simulation worker processes (one core each)')
    paper.add_argument('--reuse-data', action='store_true',
                       help='keep the bags of an earlier run in --out/data (same settings)')
    paper.add_argument('--overwrite', action='store_true',
                       help='write into an --out that already holds results.json')
    paper.add_argument('--domain-id', type=int, default=None,
                       help='ROS domain of the closed loop through ROS (default: '
                            '$ROS_DOMAIN_ID, else a random one in '
                            f'{TOOL_DOMAINS.start}-{TOOL_DOMAINS.stop - 1})')
    paper.add_argument('--quiet', action='store_true', help='no progress bars')


def main(args):
    """Run the sub-subcommand; return the exit code."""
    from riskmonitor_bench.evaluation import paper
    from riskmonitor_bench.sim import world  # noqa: F401  (here, not in a worker: the 'sim' extra)

    if (args.out / 'results.json').exists() and not (args.overwrite or args.reuse_data):
        raise FileExistsError(f'{args.out} holds an earlier run; pass --overwrite (or '
                              '--reuse-data to keep its bags)')
    make = paper.BenchSettings.quick if args.quick else paper.BenchSettings.full
    settings = make(seed=args.seed, workers=args.workers)
    results = paper.run(args.out, settings, progress=not args.quiet,
                        reuse_data=args.reuse_data, quick=args.quick, domain_id=args.domain_id)
    print(f'wrote {args.out / "results.json"}, {args.out / "report.md"} and '
          f'{args.out / "plots"} in {results["timing_s"]["total"] / 60:.1f} min')
    ros = results['ros_vs_inprocess']
    print('ROS vs in-process: ' + json.dumps(ros))
    return 0
