"""The `riskmonitor` command: one subcommand (verb) per module.

The monitor's verbs live in this package. Other packages add theirs through the
`riskmonitor.verbs` entry-point group, as ros2cli's packages add theirs: the benchmark world
(`riskmonitor_bench`, the `sim` extra) registers `sim` and `bench` there, so this package never
imports it.
"""
import argparse
import importlib
from importlib.metadata import entry_points
import sys

from riskmonitor_ros.bag import BagError
from riskmonitor_ros.cluster import ClusterError
from riskmonitor_ros.cli import args as argtypes
from riskmonitor_ros.errors import CheckpointError, RecipeError
from riskmonitor_ros.extras import MissingExtraError
from riskmonitor_ros.thresholds import ThresholdError
from riskmonitor_ros.tokens import TokenContractError

# {verb: its module}. A verb's module is imported only when the verb runs (all of them for
# `riskmonitor --help`): most import torch, a few seconds of CPU that `replay`, `record` and
# `watch` do not need.
VERBS = {
    'train': 'riskmonitor_ros.cli.train',
    'eval': 'riskmonitor_ros.cli.eval',
    'export': 'riskmonitor_ros.cli.export',
    'score': 'riskmonitor_ros.cli.score',
    'watch': 'riskmonitor_ros.cli.watch',
    'replay': 'riskmonitor_ros.cli.replay',
    'record': 'riskmonitor_ros.cli.record',
    'demo': 'riskmonitor_ros.cli.demo',
}
VERB_GROUP = 'riskmonitor.verbs'

# Errors of the user's input: one clear line and a non-zero exit, no traceback. Defined in
# modules that do not import torch.
USER_ERRORS = (BagError, CheckpointError, ClusterError, TokenContractError, FileExistsError,
               FileNotFoundError, MissingExtraError, RecipeError, ThresholdError)


def verb_loaders():
    """Return {name: function importing its module}: this package's verbs, then entry points'."""
    loaders = {name: (lambda module=module: importlib.import_module(module))
               for name, module in VERBS.items()}
    for point in sorted(entry_points(group=VERB_GROUP), key=lambda p: p.name):
        loaders.setdefault(point.name, point.load)
    return loaders


def all_verbs():
    """Return {name: verb module} of every verb (each module imported)."""
    return {name: load() for name, load in verb_loaders().items()}


def build_parser(verb=None):
    """Return the argument parser: of `verb` alone when it is a verb's name, else of every verb.

    With a verb named, only its module is imported.
    """
    loaders = verb_loaders()
    if verb in loaders:
        loaders = {verb: loaders[verb]}
    parser = argparse.ArgumentParser(
        prog='riskmonitor', description='Collision-risk monitor for end-to-end planners.')
    sub = parser.add_subparsers(dest='verb', metavar='VERB', required=True)
    for name, load in loaders.items():
        module = load()
        verb_parser = sub.add_parser(name, help=module.HELP, description=module.HELP,
                                     formatter_class=argtypes.HelpFormatter)
        module.add_arguments(verb_parser)
        # A verb may name errors of its own users' input (its module's USER_ERRORS).
        verb_parser.set_defaults(run=module.main,
                                 user_errors=getattr(module, 'USER_ERRORS', ()))
    return parser


def main(argv=None):
    """Run the command line; return the exit code."""
    argv = sys.argv[1:] if argv is None else list(argv)
    args = build_parser(argv[0] if argv else None).parse_args(argv)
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
