"""riskmonitor record: record the planner's token topics and the node's outputs into a bag."""
from pathlib import Path
import signal
import sys
import time

from riskmonitor_ros import bag
from riskmonitor_ros.cli import args as argtypes
from riskmonitor_ros.ros_context import ros_session

HELP = 'Record token topics and riskmonitor outputs into a token bag (rosbag2 MCAP).'
DEFAULT_TOPICS = (bag.PLAN_TOKEN_TOPIC, bag.MOTION_TOKENS_TOPIC, bag.COLLISION_LOSS_TOPIC,
                  '/riskmonitor/risk', '/riskmonitor/brake', '/riskmonitor/status')


def key_value(text):
    """Parse KEY=VALUE."""
    key, sep, value = text.partition('=')
    if not sep or not key:
        raise ValueError(f'expected KEY=VALUE, got {text!r}')
    return key, value


def add_arguments(parser):
    """Declare the verb's arguments."""
    parser.add_argument('topics', nargs='*', metavar='TOPIC',
                        help=f'topics to record (default: {" ".join(DEFAULT_TOPICS)})')
    parser.add_argument('--out', required=True, type=Path, help='bag directory to write')
    parser.add_argument('--overwrite', action='store_true', help='replace an existing bag')
    parser.add_argument('--all', action='store_true',
                        help='record every topic whose type has a schema in msg_schemas/')
    parser.add_argument('--n-modes', type=argtypes.positive_int, default=None,
                        help='N_m of the planner, stored as riskmonitor.n_modes for training')
    parser.add_argument('--planner', default='', help='planner name, riskmonitor.planner')
    parser.add_argument('--custom', nargs='+', type=key_value, default=[], metavar='KEY=VALUE',
                        help='more custom_data entries of the bag')
    parser.add_argument('--duration', type=argtypes.positive_float, default=None, metavar='S',
                        help='stop after S seconds (default: until Ctrl-C or SIGTERM)')
    parser.add_argument('--chunk-size', type=argtypes.positive_int, default=256 * 1024,
                        metavar='BYTES', help='MCAP chunk size: a hard kill loses at most the '
                        'chunk being written (see --flush-s)')
    parser.add_argument('--flush-s', type=argtypes.positive_float, default=1.0, metavar='S',
                        help='write the chunk in progress at least every S seconds: a hard '
                             'kill or a full disk loses at most the last S seconds')
    parser.add_argument('--compression', choices=sorted(bag.COMPRESSIONS), default='zstd',
                        help='MCAP chunk compression: zstd is smallest; lz4 and none read '
                             'faster (planner tokens hardly compress)')
    parser.add_argument('--quiet', action='store_true', help='no progress display')


def main(args):
    """Run the verb; return the exit code."""
    from rclpy.clock import Clock, ClockType
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from tqdm import tqdm

    from riskmonitor_ros.record import Recorder

    custom = dict(args.custom)
    if args.n_modes:
        custom[bag.META_N_MODES] = str(args.n_modes)
    if args.planner:
        custom[bag.META_PLANNER] = args.planner
    writer = bag.BagWriter(args.out, custom_data=custom, overwrite=args.overwrite,
                           chunk_size=args.chunk_size, compression=args.compression)
    stop = []
    # Our own handlers: SIGINT and SIGTERM end the recording and the bag is closed and indexed.
    with ros_session():
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, lambda *_: stop.append(True))
        node = Node('riskmonitor_record')
        recorder = Recorder(node, writer, args.topics or DEFAULT_TOPICS, record_all=args.all)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        discovery = node.create_timer(0.2, recorder.discover, clock=steady)
        node.create_timer(args.flush_s, writer.flush, clock=steady)
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        start, failure = time.monotonic(), None
        try:
            with tqdm(unit='msg', desc=f'record {args.out.name}', disable=args.quiet) as progress:
                while not stop and (args.duration is None
                                    or time.monotonic() - start < args.duration):
                    executor.spin_once(timeout_sec=0.1)
                    progress.update(sum(recorder.counts.values()) - progress.n)
                # What DDS has delivered (a reliable publisher counts it as received) goes in
                # too: take the messages already waiting, for at most a second.
                discovery.cancel()
                idle, deadline = 0, time.monotonic() + 1.0
                while idle < 3 and time.monotonic() < deadline:
                    written = sum(recorder.counts.values())
                    executor.spin_once(timeout_sec=0)
                    idle = idle + 1 if sum(recorder.counts.values()) == written else 0
        except OSError as exc:  # the disk full (or the bag's file system gone): stop here
            failure = exc
        finally:
            if failure is None:
                writer.close()
            else:
                writer.abandon()
            executor.shutdown()
            node.destroy_node()
    for topic, count in sorted(recorder.counts.items()):
        print(f'{topic}: {count} messages')
    if failure is not None:
        raise bag.BagError(
            f'{writer.mcap_path}: cannot write ({failure.strerror or failure}) after '
            f'{sum(recorder.counts.values())} messages; recording stopped. The chunks written '
            'before are kept (the chunk in flight is lost): replay plays the bag, score and '
            'train read it with --allow-truncated')
    print(f'wrote {args.out} ({sum(recorder.counts.values())} messages)')
    for topic in recorder.missing:
        print(f'warning: {topic} never appeared', file=sys.stderr)
    for topic, why in sorted(recorder.skipped.items()):
        print(f'warning: {topic} not recorded: {why}', file=sys.stderr)
    return 0
