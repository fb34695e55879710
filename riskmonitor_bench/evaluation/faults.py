"""Faults injected against riskmonitor_node over real DDS, repeated, with what the node did.

The node runs in its own process (a small 2-member RiskMonitor, d = 16, N_m = 3, whose risk on
the frames fed here is low, so that every brake is the fail-safe's), `timeout_s` 0.5 s,
`on_stale` and `on_invalid` brake. This process is the planner (`Planner`): it feeds frames at
10 Hz, injects a fault, feeds again, and measures the time from the fault to the node's first
brake command (`true` on `~/brake`), the frames it sent that the node did not score, whether
the node kept running, and the node's `/diagnostics` counters that the fault added.

`benchmarks/bench_faults.py` runs every fault at full counts and writes the table;
test/ros/test_faults.py runs each at a small count in CI. The recorder's faults (killed, disk
full) are in `recording_faults`.
"""
import array
from contextlib import contextmanager
from dataclasses import dataclass, field
import os
import signal
import subprocess
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Image
from std_msgs.msg import Bool
import torch

from riskmonitor_ros import tokens
from riskmonitor_ros.checkpoint import save_checkpoint
from riskmonitor_ros.model import build_model, ModelConfig
from riskmonitor_ros.node_process import NodeProcess

D, N_MODES, N_AGENTS, PERIOD_S = 16, 3, 2, 0.1
PLAN, MOTION = '/planner/plan_token', '/planner/motion_tokens'
PARAMS = {'timeout_s': 0.5, 'on_stale': 'brake', 'on_invalid': 'brake', 'max_agents': 100,
          'stale_rate_hz': 20.0, 'threads': 1, 'precision': 'fp32'}
COUNTERS = ('rejected', 'unmatched', 'resets')
BEST_EFFORT = QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT)
RELAY_IN = '/lossy_in'  # the lossy relay's input topics: RELAY_IN + PLAN, RELAY_IN + MOTION


def save_fault_checkpoint(path):
    """Write the small RiskMonitor the faults run against; return the path."""
    torch.manual_seed(0)
    save_checkpoint(path, build_model(ModelConfig(d=D, n_modes=N_MODES, n_members=2, n_heads=4,
                                                  ffn_dim=32, hidden_dim=16)), 0.99)
    return path


@dataclass
class Outcome:
    """What one fault's repetitions did: the raw figures of a table row."""

    fault: str
    repetitions: int
    brake_ms: list = field(default_factory=list)  # per repetition (nan: no brake); [] not due
    lost: int | None = 0  # healthy frames sent that the node did not score
    alive: bool = True  # the node kept running through every repetition
    counters: dict = field(default_factory=dict)  # /diagnostics counts the fault added
    notes: str = ''
    figures: dict = field(default_factory=dict)  # fault-specific numbers, for tests and notes

    @property
    def braked_every_time(self):
        """Return whether every repetition braked (None when no brake was due)."""
        return None if not self.brake_ms else not np.isnan(self.brake_ms).any()

    def row(self):
        """Return the table row: strings, '-' where a figure does not apply."""
        ms = np.array(self.brake_ms, float)
        braked = self.braked_every_time
        return {
            'fault': self.fault, 'repetitions': self.repetitions,
            'brake_ms_p50': f'{np.nanpercentile(ms, 50):.1f}' if ms.size else '-',
            'brake_ms_max': f'{np.nanmax(ms):.1f}' if ms.size else '-',
            'braked_every_time': '-' if braked is None else ('yes' if braked else 'NO'),
            'healthy_frames_lost': '-' if self.lost is None else self.lost,
            'node_kept_running': 'yes' if self.alive else 'NO',
            **{k: self.counters.get(k, '-') for k in COUNTERS},
            'notes': self.notes}


def percentiles_ms(values):
    """Return 'p50 / p99 / max ms' of latencies in seconds."""
    ms = np.asarray(values, float) * 1e3
    if not ms.size:
        return 'none'
    return f'{np.percentile(ms, 50):.1f} / {np.percentile(ms, 99):.1f} / {ms.max():.1f} ms'


class Planner:
    """The feeding side: publishers, and the node's brake, status and diagnostics as they come.

    `sent` maps each frame's stamp to when its last half was published, `scored` to when the
    node's status of it arrived (monotonic seconds); `brakes` lists (arrival, brake) commands.
    """

    def __init__(self, context, name='fault_planner', plan=PLAN, motion=MOTION,
                 status_qos=1000):
        self.node = Node(name, context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.topics = (plan, motion)
        self.set_depth(10)
        self.brakes, self.sent, self.scored, self.diag = [], {}, {}, {}
        self.node.create_subscription(Bool, '/riskmonitor/brake', self._on_brake, 100)
        self.node.create_subscription(DiagnosticArray, '/riskmonitor/status', self._on_status,
                                      status_qos)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag,
                                      status_qos)
        self.stamp, self.rng = 1_700_000_000_000_000_000, np.random.default_rng(0)

    def set_depth(self, depth):
        """(Re)create the token publishers with a history of `depth` messages."""
        for pub in (getattr(self, 'plan_pub', None), getattr(self, 'motion_pub', None)):
            if pub is not None:
                self.node.destroy_publisher(pub)
        self.plan_pub, self.motion_pub = (self.node.create_publisher(Image, topic, depth)
                                          for topic in self.topics)

    def _on_brake(self, msg):
        self.brakes.append((time.monotonic(), bool(msg.data)))

    def _on_status(self, msg):
        if any(kv.key == 'risk' for kv in msg.status[0].values):
            self.scored.setdefault(tokens.stamp_to_ns(msg.header.stamp), time.monotonic())

    def _on_diag(self, msg):
        self.diag = {kv.key: kv.value for kv in msg.status[0].values}

    def spin(self, seconds):
        """Handle callbacks for `seconds`."""
        self.spin_until(time.monotonic() + seconds)

    def spin_until(self, deadline):
        """Handle callbacks until the monotonic time `deadline`."""
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                return
            self.executor.spin_once(timeout_sec=min(left, 0.005))

    def ready(self, timeout_s=60, subscribers=1):
        """Wait until `subscribers` subscribe to the tokens and the node reports; return ok."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if (self.plan_pub.get_subscription_count() >= subscribers
                    and self.motion_pub.get_subscription_count() >= subscribers and self.diag
                    and self.node.count_publishers('/riskmonitor/brake')):
                return True
            self.executor.spin_once(timeout_sec=0.05)
        return False

    def frame(self, plan=None, motion=None, step_ns=100_000_000, halves=('plan', 'motion')):
        """Publish one frame (safe tokens of N_AGENTS agents unless given); return its stamp."""
        self.stamp += step_ns
        plan = np.zeros((1, D), np.float32) if plan is None else plan
        motion = (self.rng.normal(size=(N_AGENTS, N_MODES, D)).astype(np.float32) * 0.1
                  if motion is None else motion)
        if 'plan' in halves:
            self.plan_pub.publish(plan if isinstance(plan, Image)
                                  else tokens.array_to_image(plan, self.stamp))
        if 'motion' in halves:
            self.motion_pub.publish(motion if isinstance(motion, Image)
                                    else tokens.array_to_image(motion, self.stamp))
        self.sent[self.stamp] = time.monotonic()
        return self.stamp

    def feed(self, seconds, period_s=PERIOD_S, **frame_args):
        """Publish frames every `period_s` (paced on the clock) for `seconds`; return stamps."""
        stamps, start = [], time.monotonic()
        for i in range(int(round(seconds / period_s))):
            stamps.append(self.frame(step_ns=int(period_s * 1e9), **frame_args))
            self.spin_until(start + (i + 1) * period_s)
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

    def brakes_between(self, t0, t1):
        """Return how many brake=true commands arrived in [t0, t1]."""
        return sum(b and t0 <= t <= t1 for t, b in self.brakes)

    def lost(self, stamps, wait_s=5.0):
        """Return how many of `stamps` the node has not scored, waiting up to `wait_s` for them.

        Late is not lost: on a loaded machine a frame queued behind a 50 MB message or a burst
        can take seconds to be scored.
        """
        deadline = time.monotonic() + wait_s
        while any(s not in self.scored for s in stamps) and time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.01)
        return sum(s not in self.scored for s in stamps)

    def latencies_s(self, stamps):
        """Return publish-to-status seconds of the scored `stamps`."""
        return [self.scored[s] - self.sent[s] for s in stamps if s in self.scored]

    def counters(self):
        """Wait for a fresh /diagnostics (1 Hz); return its counters."""
        self.diag = {}
        deadline = time.monotonic() + 3.0
        while not self.diag and time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.05)
        return {k: int(self.diag.get(k, 0)) for k in COUNTERS}

    def counters_since(self, start):
        """Wait for a fresh /diagnostics; return what its counters added since `start`."""
        end = self.counters()
        return {k: end[k] - start[k] for k in COUNTERS}

    def wait_for(self, predicate, timeout_s=30):
        """Handle callbacks until predicate() holds or timeout_s pass; return predicate()."""
        deadline = time.monotonic() + timeout_s
        while not predicate() and time.monotonic() < deadline:
            self.spin(0.05)
        return bool(predicate())

    def close(self):
        """Destroy the node and its executor."""
        self.executor.shutdown()
        self.node.destroy_node()


class Rig:
    """A planner on its own ROS domain, the node under test and the fault checkpoint."""

    def __init__(self, domain, workdir):
        self.domain, self.workdir = domain, workdir
        self.checkpoint = save_fault_checkpoint(workdir / 'faults.safetensors')
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.planner = Planner(self.context)
        self.node = None

    def node_process(self, **params):
        """Start riskmonitor_node (PARAMS, then `params`) on the planner's topics."""
        return NodeProcess(self.domain, params={'checkpoint': str(self.checkpoint), **PARAMS,
                                                **params},
                           remaps={'plan_token': PLAN, 'motion_tokens': MOTION})

    def start_node(self, **params):
        """Start riskmonitor_node (node_process); wait until it reports."""
        node = self.node_process(**params)
        self.planner.diag = {}  # a report of a node stopped before does not count
        if not self.planner.ready():
            node.stop()
            raise RuntimeError(f'the node did not come up: {node.log_tail()}')
        return node

    @contextmanager
    def queues(self, depth):
        """Run the node (`qos_depth`) and the planner's publishers with `depth`-message queues."""
        self.node.stop()
        self.planner.set_depth(depth)
        self.node = self.start_node(qos_depth=depth)
        try:
            yield
        finally:
            self.node.stop()
            self.planner.set_depth(10)
            self.node = self.start_node()

    def __enter__(self):
        self.node = self.start_node()
        return self

    def __exit__(self, *_):
        if self.node is not None:
            self.node.stop()
        self.planner.close()
        rclpy.try_shutdown(context=self.context)


def _image(array_, stamp_ns, **change):
    msg = tokens.array_to_image(array_, stamp_ns)
    for key, value in change.items():
        setattr(msg, key, value)
    return msg


def bad_message(kind):
    """Return a fault that sends one broken motion message (with a good plan token)."""
    def inject(p):
        stamp = p.stamp + 100_000_000
        motion = p.rng.normal(size=(N_AGENTS, N_MODES, D)).astype(np.float32)
        if kind in ('nan', 'inf'):
            motion[0, 0, 0] = np.nan if kind == 'nan' else np.inf
            msg = _image(np.zeros((N_AGENTS * N_MODES, D), np.float32), stamp)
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


# name: (inject(planner) -> the fault's monotonic time, whether a brake is due)
INJECTED = {
    'planner stalls 1.5 s': (stall, True),
    'planner dies mid-frame': (half_frame, True),
    'wrong encoding': (bad_message('encoding'), True),
    'wrong step': (bad_message('step'), True),
    'wrong size': (bad_message('size'), True),
    'NaN token': (bad_message('nan'), True),
    'Inf token': (bad_message('inf'), True),
    'too many agents': (bad_message('too_many_agents'), True),
    '50 MB message': (bad_message('fifty_mb'), True),
    'stamps jump back and forward': (stamp_jumps, False),
}


def run_injected(rig, name, repeat):
    """Run one of INJECTED `repeat` times between healthy seconds; return its Outcome."""
    inject, brake_due = INJECTED[name]
    p, out = rig.planner, Outcome(name, repeat)
    start = p.counters()
    for _ in range(repeat):
        before = p.feed(1.0)  # healthy frames, and the brake released
        t0 = inject(p)
        after = p.feed(1.0)  # recovery
        p.spin(0.3)
        if brake_due:
            hit = p.first_brake_after(t0, 0.0)
            out.brake_ms.append(np.nan if hit is None else hit)
        else:
            out.figures['false_brakes'] = (out.figures.get('false_brakes', 0)
                                           + p.brakes_between(t0, time.monotonic()))
        out.lost += p.lost(before + after)
        out.alive &= rig.node.exited() is None
    out.counters = p.counters_since(start)
    if not brake_due:
        out.notes = f'{out.figures["false_brakes"]} brakes'
    return out


def burst(rig, repeat, seconds=60.0, factor=10):
    """Frames at `factor` x the planner's 10 Hz for `seconds`, between healthy seconds.

    The node and the planner's publishers keep one second of the burst's messages (qos_depth
    10 x factor), as a planner publishing at that rate should configure them: the default 10
    is 0.1 s at 100 Hz, less than a loaded machine can stall the node or the planner.
    """
    p = rig.planner
    out = Outcome(f'burst at {factor}x the rate for {seconds:g} s', repeat)
    with rig.queues(10 * factor):
        start, normal, fast, false_brakes = p.counters(), [], [], 0
        for _ in range(repeat):
            normal += p.feed(1.0)
            t0 = time.monotonic()
            fast += p.feed(seconds, period_s=PERIOD_S / factor)
            false_brakes += p.brakes_between(t0, time.monotonic())
            normal += p.feed(1.0)
            p.spin(0.3)
            out.alive &= rig.node.exited() is None
        out.counters = p.counters_since(start)
        out.lost = p.lost(normal + fast)  # before that node stops
    out.figures = {'sent': len(normal) + len(fast), 'burst_frames': len(fast),
                   'false_brakes': false_brakes}
    out.notes = (f'{len(fast)} burst frames; latency p50/p99/max at 10 Hz '
                 f'{percentiles_ms(p.latencies_s(normal))}, in the burst '
                 f'{percentiles_ms(p.latencies_s(fast))}; {false_brakes} brakes')
    return out


def busy_processes(count):
    """Start `count` processes that spin on a core each; return them (kill to stop)."""
    return [subprocess.Popen([sys.executable, '-c', 'while True: pass'],
                             stdin=subprocess.DEVNULL) for _ in range(count)]


def starved(rig, repeat, busy=None, seconds=3.0):
    """The CPU taken by busy processes (2 per core by default): healthy frames, then a stall."""
    p = rig.planner
    busy = 2 * (os.cpu_count() or 1) if busy is None else busy
    out = Outcome(f'CPU starved ({busy} busy processes)', repeat)
    baseline = p.feed(2.0)
    start, healthy = p.counters(), []
    procs = busy_processes(busy)
    try:
        for _ in range(repeat):
            healthy += p.feed(seconds)
            hit = p.first_brake_after(stall(p), 2.0)
            out.brake_ms.append(np.nan if hit is None else hit)
            out.alive &= rig.node.exited() is None
        p.feed(1.0)  # released again before the busy processes go
    finally:
        for proc in procs:
            proc.kill()
            proc.wait()
    p.spin(0.3)
    out.counters = p.counters_since(start)
    out.lost = p.lost(healthy)
    out.figures = {'sent': len(healthy)}
    out.notes = (f'latency p50/p99/max idle {percentiles_ms(p.latencies_s(baseline))}, '
                 f'starved {percentiles_ms(p.latencies_s(healthy))}')
    return out


class LossyRelay:
    """A relay node: best-effort in and out, passing each message with probability 1 - loss."""

    def __init__(self, context, executor, loss, seed=0):
        self.node = Node('lossy_relay', context=context)
        executor.add_node(self.node)
        self.rng, self.loss = np.random.default_rng(seed), loss
        self.passed = {'plan': set(), 'motion': set()}
        self.pubs = [self.node.create_publisher(Image, topic, BEST_EFFORT)
                     for topic in (PLAN, MOTION)]
        for half, pub in zip(self.passed, self.pubs):
            topic = RELAY_IN + (PLAN if half == 'plan' else MOTION)
            self.node.create_subscription(Image, topic, self._relay(half, pub), BEST_EFFORT)

    def _relay(self, half, pub):
        def on_message(msg):
            if self.rng.random() >= self.loss:
                pub.publish(msg)
                self.passed[half].add(tokens.stamp_to_ns(msg.header.stamp))
        return on_message

    def complete(self):
        """Return the stamps of which both halves were passed on."""
        return self.passed['plan'] & self.passed['motion']


def lossy(rig, repeat, loss=0.2, seconds=10.0):
    """20 % of each half lost on the way: best-effort input through a lossy relay.

    The node runs with best-effort QoS; the planner publishes to the relay, which drops each
    message independently. Due: every frame of which both halves passed is scored, a brake when
    no such frame came for the timeout (0.5 s), none otherwise.
    """
    rig.node.stop()  # its reliable subscriptions would not take the relay's best-effort output
    out = Outcome(f'{loss:.0%} message loss (lossy relay)', repeat)
    planner = Planner(rig.context, 'lossy_planner', RELAY_IN + PLAN, RELAY_IN + MOTION,
                      status_qos=BEST_EFFORT)
    relay = LossyRelay(rig.context, planner.executor, loss)
    node = rig.node = rig.start_node(qos_reliability='best_effort')
    try:
        if not planner.ready() or not all(
                planner.wait_for(pub.get_subscription_count) for pub in relay.pubs):
            raise RuntimeError(f'the relay and the node did not connect: {node.log_tail()}')
        start, sent, due, may, episodes = planner.counters(), [], 0, 0, 0
        for _ in range(repeat):
            t0, n = time.monotonic(), len(planner.brakes)
            stamps = planner.feed(seconds)
            t1 = planner.sent[stamps[-1]]
            planner.spin(0.5)
            sent += stamps
            # Fail-safe brakes due: gaps between complete frames longer than the timeout; and
            # those that came while frames were being fed (the node is braked before the
            # first: stale since the last repetition).
            times = sorted(planner.sent[s] for s in stamps if s in relay.complete())
            # Frames go every 0.1 s, so a gap is a whole number of periods: one of exactly the
            # timeout may or may not brake (arrival jitter), a longer one must. A shorter one
            # may too where a loaded machine delivered the frames late: the gaps between their
            # statuses' arrivals say so.
            gaps = np.diff(times)
            arrived = np.diff(sorted(planner.scored[s] for s in stamps if s in planner.scored))
            due += int(np.sum(gaps > PARAMS['timeout_s'] + PERIOD_S / 2))
            may += int(max(np.sum(gaps > PARAMS['timeout_s'] - PERIOD_S / 2),
                           np.sum(arrived > PARAMS['timeout_s'] - PERIOD_S / 2)))
            commands = planner.brakes[n - 1 if n else 0:]
            episodes += sum(b and not was and t0 < t <= t1
                            for (_, was), (t, b) in zip(commands, commands[1:]))
            out.alive &= node.exited() is None
        out.counters = planner.counters_since(start)
        complete = relay.complete() & set(sent)
        scored = {s for s in sent if s in planner.scored}
        unexpected = len(scored - complete)
        out.lost = len(complete - scored)
        alone = len((relay.passed['plan'] ^ relay.passed['motion']) & set(sent))
        out.figures = {'sent': len(sent), 'complete': len(complete), 'scored': len(scored),
                       'brake_episodes': episodes, 'brakes_due': due, 'brakes_may': may,
                       'unexpected': unexpected, 'halves_alone': alone}
        out.notes = (f'{len(sent)} frames sent, {len(complete)} complete through the relay '
                     f'({len(complete) / len(sent):.0%}), {len(scored)} scored; '
                     f'{alone} halves without their other; {episodes} brakes while fed, '
                     f'{due} gaps between complete frames over the timeout, {may - due} '
                     'of it exactly')
    finally:
        planner.close()
        relay.node.destroy_node()
        node.stop()
        rig.node = rig.start_node()  # the reliable node again, for the faults that follow
    return out


def node_restart(rig, repeat):
    """SIGKILL the node and start it again at once (the launch file adds its respawn delay).

    Measured per repetition: kill to the new node's first brake command, and the last command
    of the old node to it (the time a consumer went without one).
    """
    p, gaps = rig.planner, []
    for _ in range(repeat):
        p.feed(1.0)
        last = p.brakes[-1][0]
        os.kill(rig.node.pid, signal.SIGKILL)
        rig.node.proc.wait()
        killed = time.monotonic()
        rig.node.stop()
        rig.node = rig.node_process()  # not waited for: the wait is what is measured
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not any(t > killed for t, _ in p.brakes):
            p.frame()
            p.spin(PERIOD_S)
        first = min((t for t, _ in p.brakes if t > killed), default=None)
        if first is None:
            raise RuntimeError(f'the restarted node sent no command: {rig.node.log_tail()}')
        gaps.append(((first - last) * 1e3, (first - killed) * 1e3))
    gaps = np.array(gaps)
    out = Outcome('node SIGKILL, started again', repeat, brake_ms=[], lost=None)
    out.figures = {'kill_to_command_ms': gaps[:, 1].tolist(), 'no_command_ms': gaps[:, 0].tolist()}
    out.notes = (f'kill to the new node\'s first command {np.percentile(gaps[:, 1], 50):.0f} ms '
                 f'p50 / {gaps[:, 1].max():.0f} max; no command for '
                 f'{np.percentile(gaps[:, 0], 50):.0f} ms p50')
    return out
