"""riskmonitor demo: the node, the bundled sample bags replayed through it over ROS, a report."""
from pathlib import Path
import sys

from riskmonitor_ros.cli import args as argtypes
from riskmonitor_ros.demo import format_report, run_demo
from riskmonitor_ros.ros_context import TOOL_DOMAINS

HELP = 'Run the node on the bundled sample bags over real ROS topics and report.'


def add_arguments(parser):
    """Declare the verb's arguments."""
    parser.add_argument('--bags', nargs='+', type=argtypes.existing_path, default=None,
                        metavar='BAG', help='bags to play (default: the bundled sample bags)')
    parser.add_argument('--checkpoint', type=argtypes.existing_path, default=None,
                        help='checkpoint for the node (default: the bundled one)')
    # The sample bags hold a frame every 0.5 s of bag time and 10 s gaps between drives: at 32
    # the node gets 64 frames a second, within its pace, and the demo plays their 700 s of bag
    # time in 22 s.
    parser.add_argument('--rate', type=argtypes.positive_float, default=32.0,
                        help='playback speed factor')
    parser.add_argument('--out', type=Path, default=Path('riskmonitor_demo'),
                        help='directory for the report, CSV and plots')
    parser.add_argument('--domain-id', type=int, default=None,
                        help='ROS domain (default: $ROS_DOMAIN_ID, else a random one in '
                             f'{TOOL_DOMAINS.start}-{TOOL_DOMAINS.stop - 1})')
    parser.add_argument('--quiet', action='store_true', help='no progress bar')


def main(args):
    """Run the verb; return the exit code."""
    report = run_demo(args.out, args.bags, args.checkpoint, args.rate, args.domain_id,
                      progress=not args.quiet)
    if 'table' in report:
        print(format_report(report))
        rejected = report['node_counters'].get('rejected', '0')
        if rejected != '0':
            print(f'warning: the node refused {rejected} messages: another publisher on ROS '
                  f'domain {report["domain_id"]}? (see {report["node_log"]})', file=sys.stderr)
        print(f'report: {args.out / "report.json"} ({report["seconds"]:.0f} s)')
    if report['failure']:
        print(f'demo failed: {report["failure"]} (node log: {report["node_log"]})',
              file=sys.stderr)
        return 1
    return 0
