"""riskmonitor watch: a live terminal view of a running riskmonitor node."""
import os
import signal
import sys
import time

from riskmonitor_ros import watch_view
from riskmonitor_ros.extras import missing_extra
from riskmonitor_ros.foxglove_bridge import DEFAULT_PORT
from riskmonitor_ros.ros_context import ros_session
from riskmonitor_ros.cli import args as argtypes

HELP = ('Show a running riskmonitor node live: risk and its recent history, brake, rate, '
        'latency, rejected inputs and diagnostic level.')
PIPE_PERIOD_S = 1.0  # snapshot period when stdout is not a terminal
# --once after the diagnostics: how long to wait for a frame too (its risk, brake and status).
# The node publishes those only when it scores a frame; two diagnostics periods show one of any
# node scoring at 0.5 Hz or more, whichever of the topics matched first.
ONCE_FRAME_WAIT_S = 2.0
_ENTER, _LEAVE = '\x1b[?1049h\x1b[?25l', '\x1b[?25h\x1b[?1049l'  # alternate screen, cursor


def add_arguments(parser):
    """Declare the verb's arguments."""
    parser.add_argument('--node', default='/riskmonitor',
                        help='the node to watch: its NODE/risk, NODE/brake, NODE/status and '
                             'its /diagnostics status')
    parser.add_argument('--rate', type=argtypes.positive_float, default=5.0,
                        help='screen refreshes per second')
    parser.add_argument('--duration', type=argtypes.positive_float, default=None, metavar='S',
                        help='exit after S seconds (default: run until Ctrl-C)')
    parser.add_argument('--once', action='store_true',
                        help="print one snapshot once the node's diagnostics arrived (within "
                             '--duration, default 5 s) and a frame, or 2 s more without one, '
                             'and exit; exit 1 if no diagnostics arrived')
    parser.add_argument('--foxglove', nargs='?', type=int, const=DEFAULT_PORT, default=None,
                        metavar='PORT',
                        help='serve the node\'s topics and the planner\'s scene to the Foxglove '
                             f'app over its WebSocket protocol on PORT (default {DEFAULT_PORT}; '
                             'the viz extra) instead of drawing them here; layout: '
                             'config/foxglove_layout.json')
    parser.add_argument('--host', default='127.0.0.1',
                        help='--foxglove: the address to listen on (0.0.0.0: every interface)')
    parser.add_argument('--color', '--colour', choices=('auto', 'always', 'never'),
                        default='auto', help='ANSI colours; auto: on a terminal without '
                                             'NO_COLOR')


class Screen:
    """Draw frames in place on a terminal (alternate screen), or as snapshots into a pipe."""

    def __init__(self, stream, live):
        self.stream, self.live = stream, live
        self.drawn = None

    def __enter__(self):
        if self.live:
            self.stream.write(_ENTER)
        return self

    def draw(self, lines):
        """Show one frame."""
        self.drawn = lines
        if self.live:
            self.stream.write('\x1b[H' + ''.join(f'{line}\x1b[K\n' for line in lines)
                              + '\x1b[J')
        else:
            self.stream.write('\n'.join(lines) + '\n\n')
        self.stream.flush()

    def __exit__(self, *exc_info):
        if self.live:  # leave the last frame on the normal screen
            self.stream.write(_LEAVE + ('\n'.join(self.drawn) + '\n' if self.drawn else ''))
            self.stream.flush()


def _run(args, state, executor, stop):
    """Spin and draw until stopped; return the exit code."""
    live = sys.stdout.isatty() and not args.once
    colour = args.color == 'always' or (args.color == 'auto' and sys.stdout.isatty()
                                        and not os.environ.get('NO_COLOR'))
    duration_s = args.duration if args.duration else (5.0 if args.once else None)
    deadline = None if duration_s is None else time.monotonic() + duration_s
    period_s = 1.0 / args.rate if live else PIPE_PERIOD_S

    def frame():
        return watch_view.render(state, time.monotonic(), colour, time.strftime('%H:%M:%S'))

    with Screen(sys.stdout, live) as screen:
        next_draw_s = time.monotonic() + (0.0 if live else period_s)
        health_since_s = None  # when the first diagnostics arrived (--once)
        while not stop:
            now = time.monotonic()
            if deadline is not None and now >= deadline:
                break
            if args.once and state.level:
                health_since_s = health_since_s or now
                frame_seen = state.risks and state.brake is not None and state.frame
                if frame_seen or now - health_since_s >= ONCE_FRAME_WAIT_S:
                    break
            if now >= next_draw_s and not args.once:
                screen.draw(frame())
                next_draw_s = max(next_draw_s + period_s, now)
            wait_s = 0.05 if args.once else min(0.05, max(0.0, next_draw_s - now))
            executor.spin_once(timeout_sec=wait_s)
        if state.level or not args.once:  # a failed --once prints its error line alone
            screen.draw(frame())
    if args.once and not state.level:
        print(f'riskmonitor watch: error: no /diagnostics from {args.node} within '
              f'{duration_s:g} s (is it running, on this ROS_DOMAIN_ID?)', file=sys.stderr)
        return 1
    return 0


def main(args):
    """Run the verb; return the exit code."""
    from rclpy.executors import SingleThreadedExecutor

    from riskmonitor_ros.watch_node import WatchNode

    stop = []  # non-empty once SIGINT or SIGTERM arrived; the loop then draws once and ends
    previous = {sig: signal.signal(sig, lambda *_: stop.append(True))
                for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        if args.foxglove is not None:
            return _serve_foxglove(args, stop)
        with ros_session():
            state = watch_view.WatchState(args.node)
            node = WatchNode(args.node, state)
            executor = SingleThreadedExecutor()
            executor.add_node(node)
            try:
                return _run(args, state, executor, stop)
            finally:
                executor.shutdown()
                node.destroy_node()
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _serve_foxglove(args, stop):
    """Relay the node's topics to a Foxglove WebSocket server until stopped or --duration."""
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    from riskmonitor_ros.foxglove_bridge import describe, FoxgloveBridge

    try:
        import foxglove  # noqa: F401 (the viz extra)
    except ModuleNotFoundError as err:
        raise missing_extra('viz', '--foxglove', err) from None
    with ros_session():
        node = Node('riskmonitor_foxglove')
        try:
            bridge = FoxgloveBridge(node, args.node, args.host, args.foxglove)
        except RuntimeError as err:  # the port is taken, say
            node.destroy_node()
            print(f'riskmonitor watch: error: --foxglove {args.foxglove}: {err}',
                  file=sys.stderr)
            return 1
        print(describe(bridge), flush=True)
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        deadline = None if args.duration is None else time.monotonic() + args.duration
        try:
            while not stop and (deadline is None or time.monotonic() < deadline):
                executor.spin_once(timeout_sec=0.05)
        finally:
            print(f'relayed {bridge.relayed} messages', flush=True)
            bridge.close()
            executor.shutdown()
            node.destroy_node()
    return 0
