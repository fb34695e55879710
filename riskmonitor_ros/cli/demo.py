"""riskmonitor demo: the node, the bundled sample bags replayed through it over ROS, a report.

The whole chain a user runs: `riskmonitor_node` in its own process with the bundled checkpoint,
the sample bags played onto the planner topics (`replay.Player`, the bytes as recorded), the
node's per-frame ~/status collected here, then detection quality against the bags' labels, the
node's latency, and the plots of `riskmonitor score`. Exits non-zero when any link fails.
"""
import json
import os
from pathlib import Path
import random
import subprocess
import sys
import threading
import time

import numpy as np

from riskmonitor_ros import bag, resources
from riskmonitor_ros.cli import args as argtypes

HELP = 'Run the node on the bundled sample bags over real ROS topics and report.'
QUEUE_DEPTH = 200
# Largest risk difference between the node (one frame a pass) and offline scoring (batches of
# 64) that counts as agreement. In bf16, a GEMM of another shape can round an intermediate
# activation one bf16 step the other way: 2e-4 on one of the sample bags' 663 frames.
RISK_TOLERANCE = {'fp32': 1e-4, 'bf16': 2e-3}


def add_arguments(parser):
    """Declare the verb's arguments."""
    parser.add_argument('--bags', nargs='+', type=argtypes.existing_path, default=None,
                        metavar='BAG', help='bags to play (default: the bundled sample bags)')
    parser.add_argument('--checkpoint', type=argtypes.existing_path, default=None,
                        help='checkpoint for the node (default: the bundled one)')
    # The sample bags hold a frame every 0.5 s of bag time and 10 s gaps between drives: at 32
    # the node gets 64 frames a second, within its pace (under 10 ms a frame at N_a 50 on a CPU
    # without native bf16), and the demo plays their 700 s of bag time in 22 s.
    parser.add_argument('--rate', type=argtypes.positive_float, default=32.0,
                        help='playback speed factor')
    parser.add_argument('--out', type=Path, default=Path('riskmonitor_demo'),
                        help='directory for the report, CSV and plots')
    parser.add_argument('--domain-id', type=int, default=None,
                        help='ROS domain (default: $ROS_DOMAIN_ID, else a random free-ish one)')
    parser.add_argument('--quiet', action='store_true', help='no progress bar')


class _Collector:
    """Keep the node's per-frame status messages, keyed by frame stamp."""

    def __init__(self):
        self.frames = {}  # (bag index, stamp_ns) -> {key: value}
        self.current = 0  # the bag being played
        self.node_counters = {}  # the node's last /diagnostics values
        self.lock = threading.Lock()

    def on_diagnostics(self, msg):
        status = msg.status[0]
        if status.name.endswith(': monitor'):
            self.node_counters = {kv.key: kv.value for kv in status.values}

    def on_status(self, msg):
        status = msg.status[0]
        values = {kv.key: kv.value for kv in status.values}
        if 'risk' not in values:  # a fault status (stale or invalid input)
            return
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        with self.lock:
            self.frames[(self.current, stamp)] = values

    def wait_for_counters(self, frames, timeout_s):
        """Wait until the node's /diagnostics count `frames` scored frames, or timeout_s."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline and self.node_counters.get('frames') != str(frames):
            time.sleep(0.05)

    def wait_for(self, bag_index, count, timeout_s):
        """Wait until `count` frames of a bag have arrived, or timeout_s."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            with self.lock:
                if sum(k[0] == bag_index for k in self.frames) >= count:
                    return
            time.sleep(0.05)


def _start_node(checkpoint, env, log_path):
    # Deep queues: the demo wants every frame scored, even when the machine is busy.
    cmd = [sys.executable, '-m', 'riskmonitor_ros.node', '--ros-args',
           '-p', f'checkpoint:={checkpoint}', '-p', f'qos_depth:={QUEUE_DEPTH}',
           '-r', f'plan_token:={bag.PLAN_TOKEN_TOPIC}',
           '-r', f'motion_tokens:={bag.MOTION_TOKENS_TOPIC}']
    log = open(log_path, 'w')
    return subprocess.Popen(cmd, env=env, stdout=log, stderr=subprocess.STDOUT), log


def _node_results(paths, collected, reference):
    """Return scoring.BagScores built from what the node published, aligned to the bags."""
    from riskmonitor_ros.scoring import BagScores
    results, missing = [], 0
    for i, (path, ref) in enumerate(zip(paths, reference)):
        rows = [collected.get((i, int(s))) for s in ref.stamp_ns]
        missing += sum(r is None for r in rows)
        keep = np.array([r is not None for r in rows])
        rows = [r for r in rows if r is not None]
        n_members = sum(k.startswith('member_') for k in rows[0]) if rows else 0
        results.append(BagScores(
            path, ref.stamp_ns[keep], ref.sequence[keep], ref.n_agents[keep],
            ref.collision_loss[keep],
            np.array([float(r['risk']) for r in rows], np.float32),
            np.array([[float(r[f'member_{i}_risk']) for r in rows] for i in range(n_members)],
                     np.float32).reshape(n_members, len(rows)),
            np.array([r['brake'] == 'true' for r in rows]), ref.report))
    return results, missing


def main(args):
    """Run the verb; return the exit code."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.signals import SignalHandlerOptions
    from diagnostic_msgs.msg import DiagnosticArray
    from tqdm import tqdm

    from riskmonitor_ros import scoring
    from riskmonitor_ros.brake import BrakeSettings
    from riskmonitor_ros.cli import score as score_verb
    from riskmonitor_ros.checkpoint import load_checkpoint
    from riskmonitor_ros.replay import Player, PlaySettings
    from riskmonitor_ros.training import resolve_precision

    started = time.monotonic()
    paths = args.bags or resources.sample_bags()
    checkpoint = args.checkpoint or resources.default_checkpoint()
    model, record = load_checkpoint(checkpoint)  # fails here, clearly, before any process
    domain = args.domain_id if args.domain_id is not None else int(
        os.environ.get('ROS_DOMAIN_ID') or random.randint(30, 99))
    os.environ.update(ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    env = dict(os.environ)
    args.out.mkdir(parents=True, exist_ok=True)
    print(f'demo: {len(paths)} bags, checkpoint {Path(checkpoint).name} '
          f'({record.config.model} x{record.config.n_members}), ROS domain {domain}')
    # The reference pass gives stamps, labels and sequences of every frame, and the offline
    # risks at the node's precision (its default, auto), to compare the node's with.
    settings = BrakeSettings(threshold=record.threshold)
    precision = resolve_precision('auto', 'cpu')
    reference = [scoring.score_bag(model, p, settings, precision=precision) for p in paths]
    expected = sum(r.stamp_ns.size for r in reference)

    node_proc, node_log = _start_node(checkpoint, env, args.out / 'node.log')
    rclpy.init(domain_id=domain, signal_handler_options=SignalHandlerOptions.NO)
    node = Node('riskmonitor_demo')
    collector = _Collector()
    node.create_subscription(DiagnosticArray, '/riskmonitor/status', collector.on_status, 100)
    node.create_subscription(DiagnosticArray, '/diagnostics', collector.on_diagnostics, 10)
    player = Player(node, PlaySettings(rate=args.rate, qos_overrides={
        t: {'depth': QUEUE_DEPTH} for t in (bag.PLAN_TOKEN_TOPIC, bag.MOTION_TOKENS_TOPIC)}))
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    failure = None
    try:
        infos = [bag.read_info(p) for p in paths]
        player.advertise(infos, 0.5, wait_for=(bag.PLAN_TOKEN_TOPIC, bag.MOTION_TOKENS_TOPIC),
                         timeout_s=60)
        if node_proc.poll() is not None:
            raise RuntimeError(f'the node exited with code {node_proc.returncode}')
        deadline = time.monotonic() + 30
        while node.count_publishers('/riskmonitor/status') == 0 and time.monotonic() < deadline:
            time.sleep(0.05)
        total = sum(sum(i.message_counts.values()) for i in infos)
        with tqdm(total=total, unit='msg', desc='replay', disable=args.quiet) as progress:
            # One bag at a time: bags may reuse stamps, and a frame is known by its stamp.
            for i, (path, ref) in enumerate(zip(paths, reference)):
                collector.current = i
                player.play([path], progress)
                collector.wait_for(i, ref.stamp_ns.size, timeout_s=10)
                if node_proc.poll() is not None:
                    raise RuntimeError(f'the node exited with code {node_proc.returncode}')
        collector.wait_for_counters(len(collector.frames), timeout_s=2.5)
    except (RuntimeError, bag.BagError) as exc:
        failure = str(exc)
    except KeyboardInterrupt:
        failure = 'interrupted'
    finally:
        player.stop()
        executor.shutdown()
        spinner.join(timeout=5)  # a spin thread alive at exit aborts the process in rclpy's C++
        node.destroy_node()
        rclpy.try_shutdown()
        node_proc.send_signal(2)
        try:
            node_proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            node_proc.kill()
        node_log.close()
    if failure:
        print(f'demo failed: {failure} (node log: {args.out / "node.log"})', file=sys.stderr)
        return 1

    results, missing = _node_results(paths, collector.frames, reference)
    latency = np.array([float(v['latency_ms']) for v in collector.frames.values()])
    summary = scoring.summarize(results)
    # The node and offline scoring share the model and the brake policy: they must agree.
    agree = max(float(np.max(np.abs(r.risk - ref.risk[np.isin(ref.stamp_ns, r.stamp_ns)])))
                for r, ref in zip(results, reference) if r.risk.size)
    brake_mismatch = sum(int(np.sum(r.brake != ref.brake[np.isin(ref.stamp_ns, r.stamp_ns)]))
                         for r, ref in zip(results, reference))
    names = score_verb.bag_names(results)
    plot_paths = score_verb.write_plots(results, names, summary, settings, args.out)
    scoring.write_csv(results, args.out / 'frames.csv')
    report = {'frames_played': expected, 'frames_scored_by_node': len(collector.frames),
              'frames_missing': missing, 'latency_ms': {
                  'p50': float(np.percentile(latency, 50)),
                  'p99': float(np.percentile(latency, 99))},
              'max_abs_diff_node_vs_offline': agree, 'brake_mismatches': brake_mismatch,
              'precision': precision, 'risk_tolerance': RISK_TOLERANCE[precision],
              'node_counters': collector.node_counters,
              'summary': summary['all'],
              'plots': [str(p) for p in plot_paths],
              'seconds': time.monotonic() - started}
    (args.out / 'report.json').write_text(json.dumps(report, indent=2) + '\n')
    overall = summary['all']
    print(score_verb.format_table(summary, names))
    c = collector.node_counters
    print(f'frames: {expected} played, {len(collector.frames)} scored by the node, '
          f'{missing} missing; node counters: frames {c.get("frames")}, unmatched '
          f'{c.get("unmatched")}, late {c.get("late")}, resets {c.get("resets")}, rejected '
          f'{c.get("rejected")}')
    print(f'brake events: {overall["brake_events"]} ({overall["alarms"]} frames braked)')
    if 'metrics' in overall and 'auroc' in overall['metrics']:
        m = overall['metrics']
        print(f'detection vs labels: AUROC {100 * m["auroc"]:.1f} %, AP {100 * m["ap"]:.1f} %, '
              f'Pr50 {100 * m["pr50"]:.1f} %, collision frames {overall["collision_frames"]}'
              f' of {overall["labelled_frames"]}')
        if 'brake_recall' in overall:
            print(f'brake: {100 * overall["brake_recall"]:.1f} % of collision frames braked, '
                  f'{100 * overall.get("brake_precision", 0.0):.1f} % of braked frames collide')
    print(f'node latency (receipt to publish): p50 {report["latency_ms"]["p50"]:.2f} ms, '
          f'p99 {report["latency_ms"]["p99"]:.2f} ms; node vs offline: risk max |diff| '
          f'{agree:.1e}, {brake_mismatch} brake decisions differ')
    if c.get('rejected', '0') != '0':
        print(f'warning: the node refused {c["rejected"]} messages: another publisher on ROS '
              f'domain {domain}? (see {args.out / "node.log"})', file=sys.stderr)
    print(f'plots: {", ".join(str(p) for p in plot_paths)}')
    print(f'report: {args.out / "report.json"} ({report["seconds"]:.0f} s)')
    if missing or agree > RISK_TOLERANCE[precision] or brake_mismatch:
        print(f'demo failed: {missing} frames not scored by the node, risk difference '
              f'{agree:.1e}, {brake_mismatch} brake decisions differ', file=sys.stderr)
        return 1
    return 0
