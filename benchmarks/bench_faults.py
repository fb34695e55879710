"""Faults injected against riskmonitor_node over real DDS, repeated, with what the node did.

The node runs in its own process (a small 2-member RiskMonitor, d = 16, N_m = 3, whose risk
on the frames fed here is low, so that every brake is the fail-safe's), `timeout_s` 0.5 s,
`on_stale` and `on_invalid` brake. This process is the planner: it feeds frames at 10 Hz,
injects one fault, feeds again, and measures from the fault to the node's first brake
command (`true` on `~/brake`), the frames it sent that the node did not score, whether the
node kept running, and its `/diagnostics` counters. Each fault is repeated --repeat times (10
by default) on one node (the node SIGKILL fault starts a new one each time); the table is
written as CSV and markdown. The counters are the node's /diagnostics counts (rejected,
unmatched half frames, pairing resets) that the fault's repetitions added.

Faults covered here: the planner stalls for 1.5 s then resumes; the planner dies between the
two halves of a frame (plan token published, motion tokens never); wrong encoding, step and
size; NaN and Inf; too many agents; a 50 MB message; stamps jumping back and forward (10 s);
the node SIGKILLed and started again (the time without a brake command). Faults of the issue
not covered yet: a 10x burst for 60 s, CPU starvation, 20 % message loss through a relay,
the recorder killed and the disk full.

    python benchmarks/bench_faults.py                      # 10 repetitions, out/faults.*
    python benchmarks/bench_faults.py --repeat 3 --out /tmp/faults
"""
import argparse
import array
import csv
import os
from pathlib import Path
import signal
import sys
import tempfile
import time

from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from sensor_msgs.msg import Image
from std_msgs.msg import Bool
import torch

from bench_floor import cpu_line
from riskmonitor_ros import tokens
from riskmonitor_ros.checkpoint import save_checkpoint
from riskmonitor_ros.model import build_model, ModelConfig
from riskmonitor_ros.node_process import NodeProcess, ros_env
from riskmonitor_ros.ros_context import pick_domain

D, N_MODES, PERIOD_S = 16, 3, 0.1
PLAN, MOTION = '/planner/plan_token', '/planner/motion_tokens'
PARAMS = {'timeout_s': 0.5, 'on_stale': 'brake', 'on_invalid': 'brake', 'max_agents': 100,
          'stale_rate_hz': 20.0, 'threads': 1, 'precision': 'fp32'}


class Planner:
    """The feeding side: publishers, and the node's brake and diagnostics with arrival times."""

    def __init__(self, context):
        self.node = Node('fault_planner', context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.plan_pub = self.node.create_publisher(Image, PLAN, 10)
        self.motion_pub = self.node.create_publisher(Image, MOTION, 10)
        self.brakes, self.statuses, self.diag = [], set(), {}
        self.node.create_subscription(Bool, '/riskmonitor/brake', self._on_brake, 100)
        self.node.create_subscription(DiagnosticArray, '/riskmonitor/status', self._on_status,
                                      1000)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 10)
        self.stamp, self.rng = 1_700_000_000_000_000_000, np.random.default_rng(0)

    def _on_brake(self, msg):
        self.brakes.append((time.monotonic(), bool(msg.data)))

    def _on_status(self, msg):
        if any(kv.key == 'risk' for kv in msg.status[0].values):
            self.statuses.add(tokens.stamp_to_ns(msg.header.stamp))

    def _on_diag(self, msg):
        self.diag = {kv.key: kv.value for kv in msg.status[0].values}

    def spin(self, seconds):
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.005)

    def ready(self, timeout_s=60):
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if (self.plan_pub.get_subscription_count() and self.diag
                    and self.node.count_publishers('/riskmonitor/brake')):
                return True
            self.executor.spin_once(timeout_sec=0.05)
        return False

    def frame(self, plan=None, motion=None, step_ns=100_000_000, halves=('plan', 'motion')):
        """Publish one frame (safe tokens unless given); return its stamp."""
        self.stamp += step_ns
        plan = np.zeros((1, D), np.float32) if plan is None else plan
        motion = (self.rng.normal(size=(2, N_MODES, D)).astype(np.float32) * 0.1
                  if motion is None else motion)
        if 'plan' in halves:
            self.plan_pub.publish(plan if isinstance(plan, Image)
                                  else tokens.array_to_image(plan, self.stamp))
        if 'motion' in halves:
            self.motion_pub.publish(motion if isinstance(motion, Image)
                                    else tokens.array_to_image(motion, self.stamp))
        return self.stamp

    def feed(self, seconds):
        """Publish safe frames at 10 Hz for `seconds`; return their stamps."""
        stamps = []
        for _ in range(int(round(seconds / PERIOD_S))):
            stamps.append(self.frame())
            self.spin(PERIOD_S)
        return stamps

    def first_brake_after(self, t0, timeout_s=5.0):
        """Return ms from t0 to the first brake=true after it, or None."""
        deadline = time.monotonic() + timeout_s
        while True:
            hits = [t for t, b in self.brakes if b and t >= t0]
            if hits:
                return (hits[0] - t0) * 1e3
            if time.monotonic() >= deadline:
                return None
            self.executor.spin_once(timeout_sec=0.005)


def _image(array, stamp_ns, **change):
    msg = tokens.array_to_image(array, stamp_ns)
    for key, value in change.items():
        setattr(msg, key, value)
    return msg


def bad_message(kind):
    """Return a fault that sends one broken motion message (with a good plan token)."""
    def inject(p):
        stamp = p.stamp + 100_000_000
        motion = p.rng.normal(size=(2, N_MODES, D)).astype(np.float32)
        if kind == 'nan':
            motion[0, 0, 0] = np.nan
            msg = _image(np.zeros((2 * N_MODES, D), np.float32), stamp)
            msg.data = array.array('B', motion.astype('<f4').tobytes())
        elif kind == 'inf':
            motion[1, 2, 3] = np.inf
            msg = _image(np.zeros((2 * N_MODES, D), np.float32), stamp)
            msg.data = array.array('B', motion.astype('<f4').tobytes())
        elif kind == 'encoding':
            msg = _image(motion, stamp, encoding='64FC1')
        elif kind == 'step':
            msg = _image(motion, stamp, step=D * 4 + 4)
        elif kind == 'size':
            msg = _image(motion.reshape(-1, D)[:, :D - 1], stamp)
        elif kind == 'too_many_agents':
            msg = _image(np.zeros((101 * N_MODES, D), np.float32), stamp)
        else:  # 'fifty_mb': 50 MB of motion tokens
            msg = _image(np.zeros((50 * 2**20 // (4 * D), D), np.float32), stamp)
        t0 = time.monotonic()
        p.frame(motion=msg)
        return t0
    return inject


def stall(p):
    """The planner stops for 1.5 s (three timeouts), then resumes."""
    t0 = time.monotonic()
    p.spin(1.5)
    return t0


def half_frame(p):
    """The planner dies between the halves of a frame: the plan token, never the motion."""
    t0 = time.monotonic()
    p.frame(halves=('plan',))
    p.spin(1.5)
    return t0


def stamp_jumps(p):
    """Stamps jump 10 s back, then 10 s forward: the node resets its pairing and scores on."""
    t0 = time.monotonic()
    p.frame(step_ns=-10 * 10**9)
    p.spin(PERIOD_S)
    p.frame(step_ns=20 * 10**9)
    return t0


FAULTS = {
    'planner stalls 1.5 s': stall,
    'planner dies mid-frame': half_frame,
    'wrong encoding': bad_message('encoding'),
    'wrong step': bad_message('step'),
    'wrong size': bad_message('size'),
    'NaN token': bad_message('nan'),
    'Inf token': bad_message('inf'),
    'too many agents': bad_message('too_many_agents'),
    '50 MB message': bad_message('fifty_mb'),
    'stamps jump back and forward': stamp_jumps,
}
EXPECT_BRAKE = {'planner stalls 1.5 s', 'planner dies mid-frame', 'wrong encoding',
                'wrong step', 'wrong size', 'NaN token', 'Inf token', 'too many agents',
                '50 MB message'}


def run_fault(p, proc, name, inject, repeat):
    """Run one fault `repeat` times; return its table row."""
    times, lost, alive = [], 0, True
    p.spin(1.1)  # a fresh /diagnostics (1 Hz): the counters before
    start = dict(p.diag)
    for _ in range(repeat):
        before = p.feed(1.0)  # healthy frames, and the brake released
        t0 = inject(p)
        after = p.feed(1.0)  # recovery
        p.spin(0.3)
        if name in EXPECT_BRAKE:
            hit = p.first_brake_after(t0, 0.0)
            times.append(np.nan if hit is None else hit)
        sent = before + after
        lost += sum(s not in p.statuses for s in sent)
        alive &= proc.exited() is None
    p.spin(1.1)
    diag = {k: int(p.diag.get(k, 0)) - int(start.get(k, 0))
            for k in ('rejected', 'unmatched', 'resets')}  # this fault's counts
    ms = np.array(times, float)
    return {'fault': name, 'repetitions': repeat,
            'brake_ms_p50': f'{np.nanpercentile(ms, 50):.1f}' if ms.size else '-',
            'brake_ms_max': f'{np.nanmax(ms):.1f}' if ms.size else '-',
            'braked_every_time': 'yes' if ms.size and not np.isnan(ms).any() else (
                '-' if not ms.size else 'NO'),
            'healthy_frames_lost': lost, 'node_kept_running': 'yes' if alive else 'NO',
            'rejected': diag['rejected'], 'unmatched': diag['unmatched'],
            'resets': diag['resets']}


def node_restart(p, ckpt, domain, repeat):
    """SIGKILL the node and start it again; time without a brake command, per repetition."""
    gaps = []
    for _ in range(repeat):
        proc = NodeProcess(domain, params={'checkpoint': str(ckpt), **PARAMS},
                           remaps={'plan_token': PLAN, 'motion_tokens': MOTION})
        assert p.ready(), proc.log_tail()
        p.feed(1.0)
        last = p.brakes[-1][0]
        os.kill(proc.pid, signal.SIGKILL)
        proc.proc.wait()
        killed = time.monotonic()
        proc.stop()
        again = NodeProcess(domain, params={'checkpoint': str(ckpt), **PARAMS},
                            remaps={'plan_token': PLAN, 'motion_tokens': MOTION})
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not any(t > killed for t, _ in p.brakes):
            p.frame()
            p.spin(PERIOD_S)
        first = min(t for t, _ in p.brakes if t > killed)
        gaps.append(((first - last) * 1e3, (first - killed) * 1e3))
        again.stop()
    gaps = np.array(gaps)
    return {'fault': 'node SIGKILL, started again', 'repetitions': repeat,
            'brake_ms_p50': f'{np.percentile(gaps[:, 1], 50):.0f} (kill to the new node\'s '
                            'first command)',
            'brake_ms_max': f'{gaps[:, 1].max():.0f}', 'braked_every_time': '-',
            'healthy_frames_lost': '-', 'node_kept_running': 'restarted',
            'rejected': '-', 'unmatched': '-',
            'resets': f'no command for {np.percentile(gaps[:, 0], 50):.0f} ms p50'}


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--repeat', type=int, default=10, help='repetitions of each fault')
    parser.add_argument('--out', type=Path, default=Path('out/faults'),
                        help='write OUT.csv and OUT.md')
    parser.add_argument('--no-restart', action='store_true', help='skip the node SIGKILL fault')
    args = parser.parse_args()
    domain = pick_domain(None)
    os.environ.update(ros_env(domain))
    print(f'CPU: {cpu_line()}')
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        ckpt = Path(tmp) / 'faults.safetensors'
        torch.manual_seed(0)
        save_checkpoint(ckpt, build_model(ModelConfig(d=D, n_modes=N_MODES, n_members=2,
                                                      n_heads=4, ffn_dim=32, hidden_dim=16)),
                        0.99)
        context = rclpy.Context()
        rclpy.init(context=context, domain_id=domain)
        p = Planner(context)
        proc = NodeProcess(domain, params={'checkpoint': str(ckpt), **PARAMS},
                           remaps={'plan_token': PLAN, 'motion_tokens': MOTION})
        try:
            if not p.ready():
                raise RuntimeError(f'the node did not come up: {proc.log_tail()}')
            for name, inject in FAULTS.items():
                rows.append(run_fault(p, proc, name, inject, args.repeat))
                print(rows[-1], flush=True)
        finally:
            proc.stop()
        if not args.no_restart:
            rows.append(node_restart(p, ckpt, domain, args.repeat))
            print(rows[-1], flush=True)
        rclpy.try_shutdown(context=context)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with open(args.out.with_suffix('.csv'), 'w', newline='') as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    lines = ['| ' + ' | '.join(rows[0]) + ' |', '|' + ' --- |' * len(rows[0])]
    lines += ['| ' + ' | '.join(str(v) for v in r.values()) + ' |' for r in rows]
    args.out.with_suffix('.md').write_text('\n'.join(lines) + '\n')
    print('\n'.join(lines))
    return 0


if __name__ == '__main__':
    sys.exit(main())
