"""Soak of riskmonitor_node on the machine at hand: an hour at 20 Hz, then 10 minutes at 100 Hz.

The node runs in its own process (fp32, one torch thread, a 4-member d = 256 ensemble); this
process is the planner: it publishes frames of N_a = 50 agents open loop at the phase's rate
(each frame's send time kept by stamp) and takes each frame's `~/status`, stamped with the
frame's stamp, as its answer. Per phase it prints, with the checks of the issue "Faults, fuzz
and soak":

- frames sent and frames scored (statuses received): equal;
- the node's RSS after the first minute and at the end: within 2 %;
- the p99 of publish-to-status latency in the first and in the last minute: within 20 %.

    python benchmarks/bench_soak.py                        # 3600 s at 20 Hz, 600 s at 100 Hz
    python benchmarks/bench_soak.py --phases 20:120 100:60  # a short run

Keep the machine otherwise idle: the latency check compares minutes an hour apart. Large
tokens need the Fast DDS profile of the node latency benchmark
(FASTRTPS_DEFAULT_PROFILES_FILE=config/fastdds_large_tokens.xml) like every node benchmark.
"""
import argparse
import os
from pathlib import Path
import sys
import tempfile
import time

from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
import rclpy
import torch

from bench_floor import cpu_line
from bench_node_latency import Planner, rss_mb, start
from riskmonitor_ros import tokens
from riskmonitor_ros.checkpoint import save_checkpoint
from riskmonitor_ros.model import build_model, ModelConfig
from riskmonitor_ros.node_process import ros_env
from riskmonitor_ros.ros_context import pick_domain

MINUTE_S = 60.0


class StatusPlanner(Planner):
    """The benchmark's planner, with each frame's status arrival kept by stamp."""

    def __init__(self, context):
        super().__init__(context)
        self.arrived = {}
        self.node.create_subscription(DiagnosticArray, '/riskmonitor/status', self._on_status,
                                      1000)

    def _on_status(self, msg):
        if any(kv.key == 'risk' for kv in msg.status[0].values):  # a scored frame's
            self.arrived[tokens.stamp_to_ns(msg.header.stamp)] = time.perf_counter()


def phase(planner, pid, rate_hz, seconds, n_agents, first_index):
    """Publish at rate_hz for `seconds`; return the phase's figures."""
    rng = np.random.default_rng(rate_hz)
    plan = rng.normal(size=(1, 256)).astype(np.float32)
    motion = rng.normal(size=(n_agents, 6, 256)).astype(np.float32)
    sent_at, rss = {}, []
    period, t0 = 1.0 / rate_hz, time.perf_counter()
    next_rss = t0
    i = 0
    while time.perf_counter() - t0 < seconds:
        stamp = 1_700_000_000_000_000_000 + (first_index + i) * 10_000_000
        sent_at[stamp] = planner.send(first_index + i, plan, motion)
        i += 1
        if time.perf_counter() >= next_rss:
            rss.append((time.perf_counter() - t0, rss_mb(pid)))
            next_rss += 10.0
        while time.perf_counter() < t0 + i * period:
            planner.executor.spin_once(timeout_sec=0.0005)
    planner.wait(lambda: all(s in planner.arrived for s in sent_at), 10.0)
    rss.append((time.perf_counter() - t0, rss_mb(pid)))
    times = np.array([sent_at[s] - t0 for s in sent_at if s in planner.arrived])
    latency = np.array([(planner.arrived[s] - sent_at[s]) * 1e3 for s in sent_at
                        if s in planner.arrived])
    end = times.max() if times.size else 0.0
    first = latency[times < MINUTE_S]
    last = latency[times >= end - MINUTE_S]
    after_minute = next(r for t, r in rss if t >= MINUTE_S) if any(
        t >= MINUTE_S for t, _ in rss) else rss[-1][1]
    return {'rate_hz': rate_hz, 'seconds': seconds, 'sent': len(sent_at),
            'scored': int(latency.size), 'rss_after_minute_mb': after_minute,
            'rss_end_mb': rss[-1][1], 'p99_first_minute_ms': float(np.percentile(first, 99)),
            'p99_last_minute_ms': float(np.percentile(last, 99)),
            'p50_ms': float(np.percentile(latency, 50))}, first_index + i


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--phases', nargs='+', default=['20:3600', '100:600'],
                        metavar='HZ:SECONDS', help='rate and duration of each phase')
    parser.add_argument('--agents', type=int, default=50)
    parser.add_argument('--domain-id', type=int, default=None)
    args = parser.parse_args()
    domain = pick_domain(args.domain_id)
    os.environ.update(ros_env(domain))
    print(f'CPU: {cpu_line()}')
    with tempfile.TemporaryDirectory() as tmp:
        ckpt = Path(tmp) / 'soak.safetensors'
        torch.manual_seed(0)
        save_checkpoint(ckpt, build_model(ModelConfig(n_members=4)), 0.5)
        proc = start('node', ckpt, domain, 1, 'fp32')
        context = rclpy.Context()
        rclpy.init(context=context, domain_id=domain)
        planner = StatusPlanner(context)
        try:
            if not planner.wait(planner.ready, 60):
                raise RuntimeError(f'the node did not come up: {proc.log_tail()}')
            planner.wait(lambda: False, 2.0)
            index, failed = 0, False
            for spec in args.phases:
                rate, seconds = (float(v) for v in spec.split(':'))
                figures, index = phase(planner, proc.pid, int(rate), seconds, args.agents,
                                       index)
                rss_change = figures['rss_end_mb'] / figures['rss_after_minute_mb'] - 1
                p99_change = figures['p99_last_minute_ms'] / figures['p99_first_minute_ms'] - 1
                checks = {'sent = scored': figures['sent'] == figures['scored'],
                          'RSS within 2 %': abs(rss_change) <= 0.02,
                          'p99 within 20 %': abs(p99_change) <= 0.20}
                failed |= not all(checks.values())
                print(f'\n{rate:g} Hz for {seconds:g} s, N_a {args.agents}: sent '
                      f'{figures["sent"]}, scored {figures["scored"]}; node RSS '
                      f'{figures["rss_after_minute_mb"]:.1f} MB after a minute, '
                      f'{figures["rss_end_mb"]:.1f} MB at the end ({100 * rss_change:+.2f} %); '
                      f'p99 {figures["p99_first_minute_ms"]:.2f} ms in the first minute, '
                      f'{figures["p99_last_minute_ms"]:.2f} ms in the last '
                      f'({100 * p99_change:+.1f} %); p50 {figures["p50_ms"]:.2f} ms', flush=True)
                print('  ' + ', '.join(f'{k}: {"yes" if v else "NO"}'
                                       for k, v in checks.items()), flush=True)
            print(f'node still running: {"yes" if proc.exited() is None else "NO"}')
        finally:
            proc.stop()
            rclpy.try_shutdown(context=context)
    return 1 if failed else 0


if __name__ == '__main__':
    sys.exit(main())
