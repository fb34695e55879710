"""riskmonitor sim: the benchmark world (highway-env scenarios, the small end-to-end planner)."""
import argparse
import json
from pathlib import Path
import sys

from tqdm import tqdm

from riskmonitor_ros.cli import args as argtypes
from riskmonitor_ros.cli.common import add_ray_argument, workers_of
from riskmonitor_bench import resources
from riskmonitor_bench.sim import drive, generate, perception_stats, pipeline, scenarios
from riskmonitor_bench.sim.perception import (PerceptionConfig, perception_name,
                                              perception_profile, PlannerPerceptionError,
                                              PROFILES)

HELP = 'Run benchmark scenarios closed-loop, generate token bags, train the planner.'
FORMATTER = argtypes.HelpFormatter
USER_ERRORS = (PlannerPerceptionError,)
FUSE_CHOICES = {'auto': 'auto', 'on': True, 'off': False}  # --fuse-geometry


def _common(parser, planner=True):
    if planner:
        parser.add_argument('--planner', type=argtypes.existing_path, default=None,
                            help='planner weights (.safetensors) (default: the shipped planner, '
                                 'riskmonitor_bench/data/planner.safetensors)')
    parser.add_argument('--seed', type=int, default=0, help='base seed of every run')
    parser.add_argument('--workers', type=argtypes.positive_int, default=2,
                        help='worker processes (one core each)')
    parser.add_argument('--quiet', action='store_true', help='no progress bars')


def _perception_arg(parser):
    parser.add_argument('--perception', type=perception_name,
                        default=resources.DEFAULT_PERCEPTION,
                        metavar='{' + ','.join(PROFILES) + ',level:L}',
                        help="the perception stack's errors: 'ideal' (a mature stack: few "
                             "misses, small noise), 'uniad' (set from UniAD's published "
                             'nuScenes tracking figures: misses with range and occlusion, '
                             'tracked velocities, identity switches; docs/benchmark_world.md) '
                             "or 'level:L' of the perception sweep (0 ideal, 1 uniad, 2 twice "
                             "uniad's errors). The default is the world of the bundled "
                             'checkpoint and sample bags')


def _perception(args):
    return perception_profile(args.perception, max_agents=getattr(
        args, 'max_agents', PerceptionConfig().max_agents))


def _expert_arg(parser):
    parser.add_argument('--expert', choices=scenarios.EXPERTS, default=pipeline.EXPERT,
                        help="the driver the planner imitates: highway-env's IDM, or IDM that "
                             'also yields to road users predicted to cross its path')


def _scenario_args(parser, runs):
    parser.add_argument('--split', choices=scenarios.SPLITS, default='test',
                        help='which scenes: train, val and test scenes are disjoint')
    parser.add_argument('--set', dest='set_name', choices=scenarios.SETS, default='critical',
                        help='scenario set: nominal traffic, the three critical types or one')
    parser.add_argument('--runs', type=argtypes.positive_int, default=runs,
                        help="runs, spread round-robin over the set's scenes")
    parser.add_argument('--max-agents', type=argtypes.positive_int,
                        default=PerceptionConfig().max_agents,
                        help='perceived agents kept per frame (N_a at most)')
    _perception_arg(parser)


def add_arguments(parser):
    """Declare the sub-subcommands and their arguments."""
    sub = parser.add_subparsers(dest='sim_command', metavar='COMMAND', required=True)
    run = sub.add_parser('run', formatter_class=FORMATTER,
                         help='run scenarios closed-loop and print collision rates',
                         description='Run scenarios closed-loop (optionally with a RiskMonitor '
                                     'brake) and print the collision rate per scenario type.')
    _scenario_args(run, 30)
    run.add_argument('--brake-checkpoint', type=argtypes.existing_path, default=None,
                     help='RiskMonitor checkpoint that brakes when its risk reaches the '
                          'threshold (default: no brake)')
    run.add_argument('--threshold', type=argtypes.open_unit_interval, default=None,
                     help="brake threshold; default: the checkpoint's")
    run.add_argument('--json', type=Path, default=None, help='write the summary as JSON')
    _common(run)
    add_ray_argument(run, 'run the scenarios')
    gen = sub.add_parser('generate', formatter_class=FORMATTER, help='write a token bag',
                         description='Write a token bag of closed-loop runs (no brake): tokens, '
                                     'collision loss, waypoints, predictions, boxes, metadata.')
    gen.add_argument('out', type=Path, help='bag directory to write')
    _scenario_args(gen, 60)
    gen.add_argument('--overwrite', action='store_true', help='replace an existing bag')
    _common(gen)
    add_ray_argument(gen, 'run the scenarios (the bag holds the same tensors as a local run)')
    tp = sub.add_parser('train-planner', formatter_class=FORMATTER,
                        help='collect expert runs and train the planner',
                        description='Collect expert runs on the nominal train and val '
                                    'scenes and train the planner on them.')
    tp.add_argument('--out', type=Path, required=True, help='planner weights to write')
    tp.add_argument('--runs-per-scene', type=argtypes.positive_int,
                    default=pipeline.EXPERT_RUNS_PER_SCENE['train'],
                    help='expert runs per nominal train scene')
    tp.add_argument('--epochs', type=argtypes.positive_int, default=pipeline.PLANNER_EPOCHS,
                    help='training epochs')
    _expert_arg(tp)
    _perception_arg(tp)
    _common(tp, planner=False)
    live = sub.add_parser('drive', formatter_class=FORMATTER,
                          help='drive scenes in real time as a live ROS planner',
                          description=DRIVE_DESCRIPTION)
    _drive_args(live)
    regen = sub.add_parser('regenerate', formatter_class=FORMATTER,
                           help='rebuild planner, datasets, checkpoint and samples from scratch',
                           description=pipeline.__doc__.split('\n')[0])
    regen.add_argument('--out', type=Path, default=Path('out/sim'),
                       help='directory for datasets, logs and figures.json')
    regen.add_argument('--scale', type=argtypes.positive_float, default=1.0,
                       help='multiply every run count (1.0 = about 27,000 frames)')
    regen.add_argument('--planner-epochs', type=argtypes.positive_int,
                       default=pipeline.PLANNER_EPOCHS, help='planner training epochs')
    regen.add_argument('--planner', type=Path, default=None,
                       help='use these trained planner weights instead of collecting expert '
                            'runs and training a planner (default: train one)')
    regen.add_argument('--monitor-epochs', type=argtypes.positive_int, default=20,
                       help='RiskMonitor training epochs')
    _expert_arg(regen)
    regen.add_argument('--reuse-bags', action='store_true',
                       help="keep token bags already in OUT/bags that hold exactly the runs "
                            "this regeneration makes (same planner, seed, scenes, run seeds), "
                            "e.g. an interrupted run's or `bench paper`'s data bags")
    regen.add_argument('--install', action='store_true',
                       help='copy planner, checkpoint and sample bags over the committed ones '
                            '(a regeneration of the bundled checkpoint\'s world only)')
    regen.add_argument('--fuse-geometry', choices=FUSE_CHOICES, default='auto',
                       help="fit the fused monitor (tokens stacked with the planner's geometric "
                            "risks) into the checkpoint: auto keeps it only when its "
                            "cross-validated validation AP is above the tokens' alone")
    _perception_arg(regen)
    _common(regen, planner=False)
    stats = sub.add_parser(
        'perception-stats', formatter_class=FORMATTER,
        help="measure a perception profile against UniAD's published figures",
        description='Run scenes closed-loop under a perception profile and measure its stack '
                    'by the nuScenes tracking protocol (AMOTA, AMOTP, recall, ID switches) and '
                    "the planner's forecasts (minADE, minFDE, miss rate) against UniAD's "
                    'published nuScenes figures.')
    stats.add_argument('--split', choices=scenarios.SPLITS, default='val',
                       help='which scenes (default val: the fit used train)')
    stats.add_argument('--set', dest='set_name', choices=scenarios.SETS, default='nominal',
                       help='scenario set (default nominal: nuScenes is everyday driving)')
    stats.add_argument('--runs', type=argtypes.positive_int, default=48,
                       help="runs, spread round-robin over the set's scenes")
    stats.add_argument('--expert-only', action='store_true',
                       help='drive the expert instead of the planner: tracking figures only')
    stats.add_argument('--json', type=Path, default=None, help='write the figures as JSON')
    _perception_arg(stats)
    _common(stats)


DRIVE_DESCRIPTION = (drive.__doc__.split('\n')[0].rstrip('.') + ". It publishes the planner's "
                     "tokens through riskmonitor_ros.planner_tap and obeys the monitor's ~/brake; "
                     '--with-monitor starts riskmonitor_node beside it.')


def _drive_args(parser):
    """Declare the arguments of `sim drive` (and of the riskmonitor_sim_planner executable)."""
    _scenario_args(parser, 3)
    parser.add_argument('--planner', type=argtypes.existing_path, default=None,
                        help='planner weights (default: the shipped planner of --perception)')
    parser.add_argument('--seed', type=int, default=0, help='base seed of the runs')
    parser.add_argument('--rate', type=argtypes.positive_float, default=1.0,
                        help='simulated seconds per wall-clock second (1 = real time)')
    parser.add_argument('--no-brake', action='store_true',
                        help="publish the tokens but ignore the monitor's brake")
    parser.add_argument('--with-monitor', action='store_true',
                        help='start riskmonitor_node too (with --checkpoint, on this ROS domain) '
                             "and stop it at the end: the launch file's pair in one command")
    parser.add_argument('--checkpoint', type=argtypes.existing_path, default=None,
                        help="--with-monitor: the node's checkpoint (default: the bundled one)")
    parser.add_argument('--wait-s', type=argtypes.positive_float, default=60.0,
                        help="wait this long for the monitor's brake topic before the first "
                             'scene (it starts and warms its model)')
    parser.add_argument('--show', action='store_true',
                        help='print a line per frame: time, speed, nearest agent, the '
                             "monitor's risk and brake")
    parser.add_argument('--json', type=Path, default=None, help='write the runs as JSON')
    parser.add_argument('--domain-id', type=int, default=None,
                        help='ROS domain (default: $ROS_DOMAIN_ID, else 0)')


def drive_parser():
    """Return the parser of the riskmonitor_sim_planner executable (`sim drive`'s arguments)."""
    parser = argparse.ArgumentParser(prog='riskmonitor_sim_planner',
                                     description=DRIVE_DESCRIPTION, formatter_class=FORMATTER)
    _drive_args(parser)
    return parser


def drive_main(argv=None):
    """The riskmonitor_sim_planner executable: `sim drive` for launch files (ROS args removed)."""
    from rclpy.utilities import remove_ros_args

    args = drive_parser().parse_args(remove_ros_args(sys.argv if argv is None else argv)[1:])
    try:
        return _drive(args)
    except (PlannerPerceptionError, RuntimeError) as err:
        print(f'riskmonitor_sim_planner: error: {err}', file=sys.stderr)
        return 1


def _drive(args):
    from riskmonitor_bench.sim import world  # noqa: F401  (the 'sim' extra, imported here)

    return drive.run(args, _planner(args), _perception(args))


def _print_summary(summary):
    print(f'{summary["runs"]} runs, {summary["frames"]} frames, collision frames '
          f'{summary["collision_frames"]} ({100 * summary["collision_frame_share"]:.1f} %)')
    for kind, t in sorted(summary['by_type'].items()):
        print(f'  {kind:10s} runs {t["runs"]:4d}  collided {t["collided"]:4d} '
              f'({100 * t["collision_rate"]:5.1f} %)  collision frames '
              f'{100 * t["collision_frame_share"]:5.1f} %  brake frames {t["brake_frames"]}')


def _run(args):
    specs = generate.run_specs(args.split, args.set_name, args.runs, args.seed)
    results = generate.imap_runs(specs, _planner(args), workers_of(args), _perception(args),
                                 brake_checkpoint=args.brake_checkpoint,
                                 threshold=args.threshold)
    runs = [meta for meta, _ in tqdm(results, total=len(specs), unit='run',
                                     disable=args.quiet)]
    summary = generate.summarize(runs)
    _print_summary(summary)
    if args.json:
        args.json.write_text(json.dumps({**summary, 'runs_table': runs}, indent=2) + '\n')
    return 0


def _planner(args):
    """Return the planner weights to run, refused if trained under another perception."""
    from riskmonitor_bench.sim.planner import load_planner

    try:
        path = args.planner or resources.planner_for(args.perception)
    except KeyError as err:
        raise PlannerPerceptionError(err.args[0]) from None
    pipeline.check_planner_perception(path, load_planner(path)[1], _perception(args))
    return path


def _perception_stats(args):
    planner = None if args.expert_only else _planner(args)
    specs = generate.run_specs(args.split, args.set_name, args.runs, args.seed)
    figures = perception_stats.measure(_perception(args), specs, planner, args.workers,
                                       not args.quiet)
    print(f'perception {args.perception}: {figures["runs"]} runs, {figures["frames"]} '
          f'frames, {figures["objects"]} true objects within {perception_stats.EVAL_RANGE_M:g} m')
    print(f'{"metric":26s} {"UniAD (nuScenes val)":>21s} {"measured":>9s}')
    for name, target, value in perception_stats.comparison(figures):
        print(f'{name:26s} {target:21.4f} {value:9.4f}')
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({'perception': _perception(args).to_dict(),
                                         'figures': figures,
                                         'uniad': perception_stats.UNIAD_FIGURES},
                                        indent=2) + '\n')
    return 0


def main(args):
    """Run the sub-subcommand; return the exit code."""
    from riskmonitor_bench.sim import world  # noqa: F401  (here, not in a worker: the 'sim' extra)

    if args.sim_command == 'run':
        return _run(args)
    if args.sim_command == 'perception-stats':
        return _perception_stats(args)
    if args.sim_command == 'drive':
        return _drive(args)
    if args.sim_command == 'generate':
        if args.out.exists() and not args.overwrite:
            raise FileExistsError(f'{args.out} exists; pass --overwrite to replace it')
        summary = generate.generate_bag(args.out, args.split, args.set_name, args.runs,
                                        _planner(args), args.seed, workers_of(args),
                                        args.overwrite, not args.quiet, _perception(args))
        print(f'wrote {args.out}: {summary["frames_per_s"]:.1f} frames/s')
        _print_summary(summary)
        return 0
    if args.sim_command == 'train-planner':
        runs = {**pipeline.EXPERT_RUNS_PER_SCENE, 'train': args.runs_per_scene}
        info = pipeline.train_default_planner(args.out, runs, args.seed, args.workers,
                                              args.epochs, not args.quiet, args.expert,
                                              _perception(args))
        expert = info['expert']
        print(f'expert: {expert["train"]["frames"]} train frames '
              f'({expert["train"]["collided_runs"]} runs collided), '
              f'{expert["val"]["frames"]} val')
        print(f'wrote {args.out}: {json.dumps(info["log"][-2])}')
        return 0
    figures = pipeline.regenerate(args.out, args.scale, args.seed, args.workers,
                                  args.planner_epochs, args.monitor_epochs, args.install,
                                  not args.quiet, args.planner, args.expert, args.reuse_bags,
                                  _perception(args), FUSE_CHOICES[args.fuse_geometry])
    print(json.dumps(figures, indent=2, sort_keys=True))
    return 0
