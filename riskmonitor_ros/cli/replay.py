"""riskmonitor replay: play token bags onto ROS topics with their original timing."""
from pathlib import Path
import re
import signal
import sys
import threading

import yaml

from riskmonitor_ros import bag
from riskmonitor_ros.cli import args as argtypes
from riskmonitor_ros.ros_context import ros_session

HELP = 'Play recorded token bags onto ROS topics (serialized bytes, original timing).'


def remap(text):
    """Parse old:=new."""
    old, sep, new = text.partition(':=')
    if not sep or not old or not new:
        raise ValueError(f'remap must be OLD:=NEW, got {text!r}')
    return old, new


def regex(text):
    """Parse a regular expression."""
    re.compile(text)
    return text


def add_arguments(parser):
    """Declare the verb's arguments."""
    parser.add_argument('bags', nargs='+', type=argtypes.existing_path, metavar='BAG',
                        help='bags to play, one after another')
    parser.add_argument('--rate', type=argtypes.positive_float, default=1.0,
                        help='playback speed factor')
    parser.add_argument('--loop', action='store_true', help='play again and again')
    parser.add_argument('--topics', nargs='+', metavar='TOPIC', help='play only these topics')
    parser.add_argument('--exclude', nargs='+', default=[], metavar='TOPIC',
                        help='do not play these topics')
    parser.add_argument('--exclude-regex', type=regex, default='', metavar='REGEX',
                        help='do not play topics matching this regular expression')
    parser.add_argument('--remap', nargs='+', type=remap, default=[], metavar='OLD:=NEW',
                        help='publish a recorded topic under another name')
    parser.add_argument('--start-offset', type=argtypes.non_negative_float, default=0.0,
                        metavar='S', help="skip the first S seconds of each bag")
    parser.add_argument('--playback-duration', type=argtypes.positive_float, default=None,
                        metavar='S', help='play at most S seconds of bag time per bag')
    parser.add_argument('--clock', type=argtypes.positive_float, nargs='?', const=40.0,
                        default=0.0, metavar='HZ',
                        help='publish /clock (for use_sim_time) at HZ (40 if no value)')
    parser.add_argument('--qos-profile-overrides-path', type=Path, metavar='YAML',
                        help='per-topic QoS, as rosbag2\'s: {topic: {reliability: '
                        'best_effort|reliable, durability: volatile|transient_local, '
                        'history: keep_last|keep_all, depth: N}}')
    parser.add_argument('--start-paused', action='store_true',
                        help='start paused; resume with the ~/resume service or the space key')
    parser.add_argument('--timing', choices=('log', 'stamp'), default='log',
                        help='pace by the MCAP log time or by header.stamp')
    parser.add_argument('--delay', type=argtypes.non_negative_float, default=1.0, metavar='S',
                        help='advertise every topic, then wait S seconds for discovery before '
                             'the first message')
    parser.add_argument('--wait-for', nargs='+', default=[], metavar='TOPIC',
                        help='before playing, wait until these (published) topics have a '
                             'subscriber, e.g. the node under test')
    parser.add_argument('--no-keys', action='store_true',
                        help='do not read keys (space: pause/resume, s: play next) from a TTY')
    parser.add_argument('--quiet', action='store_true', help='no progress bar')


def load_qos_overrides(path):
    """Return {topic: {policy: value}} from a QoS overrides YAML file; BagError if it is bad."""
    if path is None:
        return {}
    from riskmonitor_ros.replay import check_qos_override

    if not path.is_file():
        raise bag.BagError(f'{path}: no such QoS overrides file')
    try:
        data = yaml.safe_load(path.read_text()) or {}
    except yaml.YAMLError as exc:
        mark = getattr(exc, 'problem_mark', None)
        where = f' at line {mark.line + 1}, column {mark.column + 1}' if mark else ''
        problem = getattr(exc, 'problem', None) or str(exc).splitlines()[0]
        raise bag.BagError(f'{path}: not YAML{where}: {problem}') from None
    if not isinstance(data, dict) or not all(isinstance(v, dict) for v in data.values()):
        raise bag.BagError(f'{path}: expected a mapping of topic -> QoS policies')
    for topic, policies in data.items():
        try:
            check_qos_override(policies)
        except ValueError as exc:
            raise bag.BagError(f'{path}: {topic}: {exc}') from None
    return data


def _keys(player, stop):
    """Space toggles pause, s plays the next message (terminal in cbreak mode)."""
    import termios
    import tty
    fd = sys.stdin.fileno()
    saved = termios.tcgetattr(fd)
    try:
        tty.setcbreak(fd)
        import select
        while not stop.is_set():
            if select.select([sys.stdin], [], [], 0.1)[0]:
                key = sys.stdin.read(1)
                if key == ' ':
                    player.toggle_paused()
                elif key == 's':
                    player.play_next()
    finally:
        termios.tcsetattr(fd, termios.TCSADRAIN, saved)


def main(args):
    """Run the verb; return the exit code."""
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from tqdm import tqdm

    from riskmonitor_ros.replay import Player, PlaySettings

    settings = PlaySettings(
        rate=args.rate, loop=args.loop, topics=args.topics, exclude=args.exclude,
        exclude_regex=args.exclude_regex, remap=dict(args.remap),
        start_offset_s=args.start_offset, duration_s=args.playback_duration,
        clock_hz=args.clock, qos_overrides=load_qos_overrides(args.qos_profile_overrides_path),
        start_paused=args.start_paused, timing=args.timing)
    infos = [bag.read_info(p, allow_truncated=True) for p in args.bags]
    # Our own signal handling: Ctrl-C and SIGTERM stop playback between two messages. Both only
    # set the player's stop flag: a KeyboardInterrupt raised where Python ignores exceptions
    # (a generator being finalised as a loop starts over) would be lost, and --loop go on.
    with ros_session():
        node = Node('riskmonitor_replay')
        player = Player(node, settings)
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, lambda *_: player.stop())
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        spinner = threading.Thread(target=executor.spin, daemon=True)
        spinner.start()
        stop_keys = threading.Event()
        if not args.no_keys and sys.stdin.isatty():
            threading.Thread(target=_keys, args=(player, stop_keys), daemon=True).start()
        total = None if args.loop else sum(
            n for info in infos for t, n in info.message_counts.items() if player.wanted(t))
        player.advertise(infos, args.delay, args.wait_for)
        if args.start_paused:
            print('paused: call ~/resume (or press space) to start', file=sys.stderr)
        try:
            with tqdm(total=total, unit='msg', desc='replay', disable=args.quiet) as progress:
                report = player.play(args.bags, progress)
            late = player.wait_for_delivery()
        finally:
            stop_keys.set()
            executor.shutdown()
            spinner.join(timeout=5)  # a spin thread alive at exit aborts the process (rclpy)
            node.destroy_node()
    published = sum(report.published.values())
    print(f'published {published} messages on {len(report.published)} topics'
          + (f' ({report.loops} loops)' if args.loop else ''))
    if late:
        print(f'warning: subscribers had not acknowledged every message on {", ".join(late)} '
              'within 2 s of the end', file=sys.stderr)
    for error in report.truncated:
        print(f'warning: {error}; the rest of that recording is lost', file=sys.stderr)
    return 0
