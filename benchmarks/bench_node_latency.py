"""End-to-end latency of riskmonitor_node, side by side with the transport floor and a naive node.

From the planner's publish to the brake message's arrival at a subscriber, over real Fast DDS on
loopback, each node in its own process; the client is planner and subscriber at once and sends
the next frame when the brake of the previous one arrived. In one run, for N_a = 50 (UniAD-like)
and 300 (VAD-like), d = 256, N_m = 6, a 4-member ensemble on the CPU:

- echo:  pairs the two token messages and publishes a brake at once (the transport floor);
- unfolded: riskmonitor_node running the trained module as it is, without the folding of the
  agents' affine maps into the query (inference.py);
- node:  riskmonitor_node as shipped (all members in one batched pass, folded), under the
  backend asked for (its backend parameter: torch, or onnxruntime on the checkpoint's export).

The scoring nodes run at each precision asked for (the node's precision parameter; bf16 casts
the weights once at start-up). --model-p99 MS_50 MS_300 (the model's own p99 at those agent
counts, measured by bench_floor.py in the same run) adds the check
node p99 <= echo p99 + model p99 + 1 ms.

    python benchmarks/bench_node_latency.py                  # 2,000 frames per case
    python benchmarks/bench_node_latency.py --soak-s 600     # plus 100 Hz for 10 min, N_a 50
    python benchmarks/bench_node_latency.py --kinds echo node --precision bf16 --threads 1
    python benchmarks/bench_node_latency.py --kinds echo node --backend onnxruntime
"""
import argparse
import os
from pathlib import Path
import sys
import tempfile
import time

import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from sensor_msgs.msg import Image
from std_msgs.msg import Bool, Float32
import torch

from riskmonitor_ros import tokens
from riskmonitor_ros.checkpoint import load_checkpoint, save_checkpoint
from riskmonitor_ros.model import build_model, ModelConfig
from riskmonitor_ros.node import RiskMonitorNode, spin
from riskmonitor_ros.node_process import NodeProcess, ros_env
from riskmonitor_ros.ros_context import pick_domain

PLAN, MOTION = '/planner/plan_token', '/planner/motion_tokens'
REMAPS = {'plan_token': PLAN, 'motion_tokens': MOTION}


class EchoNode(Node):
    """Pair plan and motion messages by stamp and publish a brake: transport only."""

    def __init__(self):
        super().__init__('riskmonitor')
        self.pending = {}
        self.pub = self.create_publisher(Bool, '~/brake', 10)
        self.create_subscription(Image, 'plan_token', self.on_msg, 10)
        self.create_subscription(Image, 'motion_tokens', self.on_msg, 10)

    def on_msg(self, msg):
        key = (msg.header.stamp.sec, msg.header.stamp.nanosec)
        if self.pending.pop(key, None) is None:
            self.pending[key] = msg
        else:
            self.pub.publish(Bool(data=False))


def run_role(role, ros_args):
    """Run one of the benchmark's own nodes (a child process)."""
    rclpy.init(args=ros_args)
    if role == 'echo':
        node = EchoNode()
    else:
        node = RiskMonitorNode()
        # unfolded: the trained module as it is, all members in one pass, in the graph's place
        graph = node.scorer.graph.graph
        graph.model = load_checkpoint(node.scorer.path)[0].eval().to(graph.dtype)
        graph.model.calibration = None  # the graph applies it
    spin(node)


def start(kind, checkpoint, domain_id, threads, precision, backend='torch'):
    """Start the node of `kind` in a child process (riskmonitor_node, or a role of this script)."""
    params = {'checkpoint': str(checkpoint), 'timeout_s': 30.0, 'threads': int(threads),
              'precision': precision, 'backend': backend}
    command = None if kind == 'node' else [sys.executable, __file__, '--role', kind]
    return NodeProcess(domain_id, params=None if kind == 'echo' else params, remaps=REMAPS,
                       command=command)


class Planner:
    """The client: publishes frames, times the brake replies."""

    def __init__(self, context):
        self.node = Node('bench_planner', context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.plan_pub = self.node.create_publisher(Image, PLAN, 10)
        self.motion_pub = self.node.create_publisher(Image, MOTION, 10)
        self.brakes = 0
        self.risks = 0
        self.node.create_subscription(Bool, '/riskmonitor/brake', self._on_brake, 10)
        self.node.create_subscription(Float32, '/riskmonitor/risk', self._on_risk, 10)
        self.arrival = None

    def _on_brake(self, _):
        self.brakes += 1
        self.arrival = time.perf_counter()

    def _on_risk(self, _):
        self.risks += 1

    def wait(self, predicate, timeout_s):
        deadline = time.monotonic() + timeout_s
        while not predicate() and time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.001)
        return predicate()

    def ready(self):
        return (self.plan_pub.get_subscription_count() and self.motion_pub.get_subscription_count()
                and self.node.count_publishers('/riskmonitor/brake'))

    def send(self, i, plan, motion):
        stamp = 1_700_000_000_000_000_000 + i * 10_000_000
        plan_msg = tokens.array_to_image(plan, stamp)
        motion_msg = tokens.array_to_image(motion, stamp)
        sent = time.perf_counter()
        self.plan_pub.publish(plan_msg)
        self.motion_pub.publish(motion_msg)
        return sent

    def ping_pong(self, frames, n_agents, rng):
        """Return the latencies (ms) of `frames` frames sent one after another."""
        plan = rng.normal(size=(1, 256)).astype(np.float32)
        motion = rng.normal(size=(n_agents, 6, 256)).astype(np.float32)
        latencies = []
        for i in range(frames + 50):  # 50 warm-up frames
            before = self.brakes
            sent = self.send(i, plan, motion)
            if not self.wait(lambda: self.brakes > before, 5.0):
                raise RuntimeError(f'no brake for frame {i}')
            if i >= 50:
                latencies.append((self.arrival - sent) * 1e3)
        return np.array(latencies)


def rss_mb(pid):
    for line in Path(f'/proc/{pid}/status').read_text().splitlines():
        if line.startswith('VmRSS:'):
            return int(line.split()[1]) / 1024
    return float('nan')


def soak(planner, node_pid, seconds, rate_hz=100, n_agents=50):
    """Publish at rate_hz for `seconds`; return (sent, scored, RSS start, RSS end)."""
    rng = np.random.default_rng(1)
    plan = rng.normal(size=(1, 256)).astype(np.float32)
    motion = rng.normal(size=(n_agents, 6, 256)).astype(np.float32)
    planner.wait(lambda: False, 0.5)  # let the last ping-pong replies arrive first
    start_risks = planner.risks
    period = 1.0 / rate_hz
    t0 = time.perf_counter()
    sent = 0
    rss_start = None
    while time.perf_counter() - t0 < seconds:
        planner.send(10**6 + sent, plan, motion)
        sent += 1
        if sent == rate_hz * 10:
            rss_start = rss_mb(node_pid)  # after 10 s of warm-up
        while time.perf_counter() < t0 + sent * period:
            planner.executor.spin_once(timeout_sec=0.0005)
    planner.wait(lambda: planner.risks - start_risks >= sent, 5.0)
    return sent, planner.risks - start_risks, rss_start, rss_mb(node_pid)


def main():
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--role', choices=['echo', 'unfolded'], help=argparse.SUPPRESS)
    parser.add_argument('--frames', type=int, default=2000)
    parser.add_argument('--agents', type=int, nargs='+', default=[50, 300])
    parser.add_argument('--kinds', nargs='+', default=['echo', 'unfolded', 'node'],
                        choices=('echo', 'unfolded', 'node'))
    parser.add_argument('--backend', choices=('torch', 'onnxruntime'), default='torch',
                        help="the node's backend parameter (onnxruntime: the checkpoint's "
                             'export, made first)')
    parser.add_argument('--model-p99', type=float, nargs='+', default=None,
                        metavar='MS', help="the model's p99 at each of --agents (ms), for the "
                                           'check node p99 <= echo p99 + model p99 + 1 ms')
    parser.add_argument('--soak-s', type=float, default=0.0,
                        help='also publish at 100 Hz (N_a 50) to the node for this long')
    parser.add_argument('--domain-id', type=int, default=None,
                        help='ROS domain (default: $ROS_DOMAIN_ID, else a random tool domain)')
    parser.add_argument('--precision', nargs='+', default=['fp32', 'bf16'],
                        choices=('fp32', 'bf16', 'int8', 'auto'),
                        help='precisions of the node cases, side by side')
    parser.add_argument('--threads', type=int, default=0,
                        help="the node's torch threads (its threads parameter; 0 = default)")
    args, ros_args = parser.parse_known_args()
    if args.role:
        return run_role(args.role, ros_args)
    args.domain_id = pick_domain(args.domain_id)
    os.environ.update(ros_env(args.domain_id))
    with tempfile.TemporaryDirectory() as tmp:
        ckpt = Path(tmp) / 'bench.safetensors'
        torch.manual_seed(0)
        save_checkpoint(ckpt, build_model(ModelConfig(n_members=4)), 0.5)
        if args.backend == 'onnxruntime':
            from riskmonitor_ros import onnx_model
            onnx_model.export(ckpt, Path(tmp) / 'bench.onnx')
            ckpt = Path(tmp) / 'bench.onnx'
        context = rclpy.Context()
        rclpy.init(context=context, domain_id=args.domain_id)
        print(f'{os.cpu_count()} cores, torch {torch.__version__}, {args.frames} frames per '
              'case, publish -> brake arrival, ms')
        print(f'{"node":>22} {"N_a":>4} {"p50":>7} {"p90":>7} {"p99":>7} {"max":>7}')
        cases = [(kind, precision) for kind in args.kinds
                 for precision in (['-'] if kind == 'echo' else args.precision)]
        p99 = {}
        for kind, precision in cases:
            proc = start(kind, ckpt, args.domain_id, args.threads, precision, args.backend)
            name = kind if kind == 'echo' else f'{kind} {args.backend} {precision}'

            planner = Planner(context)
            try:
                if not planner.wait(planner.ready, 60):
                    raise RuntimeError(f'{name} did not come up: {proc.log_tail()}')
                for n_agents in args.agents:
                    lat = planner.ping_pong(args.frames, n_agents, np.random.default_rng(0))
                    p50, p90, p99[kind, precision, n_agents] = np.percentile(lat, [50, 90, 99])
                    print(f'{name:>22} {n_agents:4d} {p50:7.2f} {p90:7.2f} '
                          f'{p99[kind, precision, n_agents]:7.2f} {lat.max():7.2f}', flush=True)
                if kind == 'node' and args.soak_s > 0:
                    sent, scored, rss0, rss1 = soak(planner, proc.pid, args.soak_s)
                    print(f'soak: {args.soak_s:.0f} s at 100 Hz, N_a 50: sent {sent}, scored '
                          f'{scored}, dropped {sent - scored}; node RSS {rss0:.1f} MB after '
                          f'10 s, {rss1:.1f} MB at the end')
            finally:
                planner.node.destroy_node()
                proc.stop(timeout_s=20)
        rclpy.try_shutdown(context=context)
    if args.model_p99 and 'echo' in args.kinds and 'node' in args.kinds:
        for precision in args.precision:
            for n_agents, model in zip(args.agents, args.model_p99):
                node, echo = p99['node', precision, n_agents], p99['echo', '-', n_agents]
                print(f'node {args.backend} {precision} N_a {n_agents}: p99 {node:.2f} ms, '
                      f'echo p99 + model p99 + 1 = {echo:.2f} + {model:.2f} + 1 = '
                      f'{echo + model + 1:.2f} ms: '
                      f'{"met" if node <= echo + model + 1 else "NOT met"}')


if __name__ == '__main__':
    sys.exit(main())
