"""How long riskmonitor_node takes to start, as a new interpreter and forked from the fork server.

Each round starts the node on a fresh ROS domain (the bundled checkpoint unless --checkpoint),
waits until a client sees its ~/brake publisher and its first /diagnostics, then stops it
(SIGINT), once with each start (node_process.START_ENV: `exec`, python -m riskmonitor_ros.node;
`fork`, from multiprocessing's fork server that imported the node once, as the test suite
does). The first forked start includes the server's own imports. Printed: start-to-ready
seconds per round and in all, the CPU of the new interpreters, and the ratio of the medians.

    python benchmarks/bench_node_start.py              # 5 rounds
    python benchmarks/bench_node_start.py --rounds 10
"""
import argparse
import os
import resource
import sys
import tempfile
import time
from pathlib import Path

from bench_floor import cpu_line
from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from riskmonitor_ros.node_process import NodeProcess, START_ENV
from riskmonitor_ros.resources import DEFAULT_CHECKPOINT
from riskmonitor_ros.ros_context import pick_domain


def ready_s(start, checkpoint, log_dir, timeout_s=60.0):
    """Start the node with START_ENV=start; return seconds until it reports, then stop it."""
    os.environ[START_ENV] = start
    domain = pick_domain(None)
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain)
    client = Node('start_probe', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(client)
    diagnostics = []
    client.create_subscription(DiagnosticArray, '/diagnostics', diagnostics.append, 10)
    t0 = time.monotonic()
    node = NodeProcess(domain, params={'checkpoint': str(checkpoint)},
                       log_path=Path(log_dir) / f'{start}_{domain}.log')
    try:
        while not (diagnostics and client.count_publishers('/riskmonitor/brake')):
            if time.monotonic() - t0 > timeout_s or node.exited() is not None:
                raise RuntimeError(f'the node did not come up: {node.log_tail()}')
            executor.spin_once(timeout_sec=0.01)
        return time.monotonic() - t0
    finally:
        node.stop()
        executor.shutdown()
        client.destroy_node()
        rclpy.try_shutdown(context=context)


def children_cpu_s():
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--rounds', type=int, default=5)
    parser.add_argument('--checkpoint', type=Path, default=DEFAULT_CHECKPOINT)
    args = parser.parse_args()
    print(f'CPU: {cpu_line()}; checkpoint {args.checkpoint.name}')
    times = {'exec': [], 'fork': []}
    with tempfile.TemporaryDirectory() as tmp:
        for start in times:  # all exec rounds first: the fork server's children are not ours
            cpu = children_cpu_s()
            for _ in range(args.rounds):
                times[start].append(ready_s(start, args.checkpoint, tmp))
            cpu = children_cpu_s() - cpu
            t = np.array(times[start])
            # A forked node is the fork server's child, not ours: its CPU is not counted.
            spent = f'; CPU of the node processes {cpu:.1f} s' if start == 'exec' else ''
            print(f'{start:>4}: start to ready {", ".join(f"{x:.2f}" for x in t)} s; median '
                  f'{np.median(t):.2f} s, {t.sum():.1f} s in all{spent}')
    ratio = np.median(times['exec']) / np.median(times['fork'])
    print(f'median start to ready: exec / fork = {ratio:.1f}x')
    return 0


if __name__ == '__main__':
    sys.exit(main())
