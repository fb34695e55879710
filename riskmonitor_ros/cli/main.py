"""The `riskmonitor` command: one subcommand (verb) per module.

The monitor's verbs live in this package. Other packages add theirs through the
`riskmonitor.verbs` entry-point group, as ros2cli's packages add theirs: the benchmark world
(`riskmonitor_bench`, the `sim` extra) registers `sim` and `bench` there, so this package never
imports it.
"""
import argparse
from importlib.metadata import entry_points
import sys

from riskmonitor_ros.bag import BagError
from riskmonitor_ros.checkpoint import CheckpointError
from riskmonitor_ros.cluster import ClusterError
from riskmonitor_ros.cli import args as argtypes
from riskmonitor_ros.cli import demo as demo_verb
from riskmonitor_ros.cli import eval as eval_verb
from riskmonitor_ros.cli import export as export_verb
from riskmonitor_ros.cli import record as record_verb
from riskmonitor_ros.cli import replay as replay_verb
from riskmonitor_ros.cli import score as score_verb
from riskmonitor_ros.cli import train as train_verb
from riskmonitor_ros.cli import watch as watch_verb
from riskmonitor_ros.extras import MissingExtraError
from riskmonitor_ros.recipe import RecipeError
from riskmonitor_ros.thresholds import ThresholdError
from riskmonitor_ros.tokens import TokenContractError

VERBS = {
    'train': train_verb,
    'eval': eval_verb,
    'export': export_verb,
    'score': score_verb,
    'watch': watch_verb,
    'replay': replay_verb,
    'record': record_verb,
    'demo': demo_verb,
}
VERB_GROUP = 'riskmonitor.verbs'

# Errors of the user's input: one clear line and a non-zero exit, no traceback.
USER_ERRORS = (BagError, CheckpointError, ClusterError, TokenContractError, FileExistsError,
               FileNotFoundError, MissingExtraError, RecipeError, ThresholdError)


def all_verbs():
    """Return {name: verb module}: this package's verbs, then those of the entry points."""
    verbs = dict(VERBS)
    for point in sorted(entry_points(group=VERB_GROUP), key=lambda p: p.name):
        verbs.setdefault(point.name, point.load())
    return verbs


def build_parser():
    """Return the argument parser with every verb."""
    parser = argparse.ArgumentParser(
        prog='riskmonitor', description='Collision-risk monitor for end-to-end planners.')
    sub = parser.add_subparsers(dest='verb', metavar='VERB', required=True)
    for name, module in all_verbs().items():
        verb = sub.add_parser(name, help=module.HELP, description=module.HELP,
                              formatter_class=argtypes.HelpFormatter)
        module.add_arguments(verb)
        # A verb may name errors of its own users' input (its module's USER_ERRORS).
        verb.set_defaults(run=module.main, user_errors=getattr(module, 'USER_ERRORS', ()))
    return parser


def main(argv=None):
    """Run the command line; return the exit code."""
    args = build_parser().parse_args(argv)
    try:
        return args.run(args)
    except USER_ERRORS + tuple(args.user_errors) as err:
        print(f'riskmonitor {args.verb}: error: {err}', file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f'riskmonitor {args.verb}: interrupted', file=sys.stderr)
        return 130


if __name__ == '__main__':
    sys.exit(main())
