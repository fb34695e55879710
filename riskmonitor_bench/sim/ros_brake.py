"""RiskMonitor in the loop over real ROS topics: a brake source that asks riskmonitor_node.

The only module of `sim/` that imports ROS. `RosBrakeSource` lives in the simulator's process:
after every planner frame it publishes the frame's plan token and motion tokens (bf16-rounded,
as the bags and the in-process `policies.RiskMonitorPolicy` have them) as stamped token-contract
Images, spins its own executor until the node's `~/status` with exactly that stamp arrives and
returns the node's brake, which `episode.run_episode` applies over the next control interval.

Frame stamps come from a `FrameClock`: run k's frames at base + k * period + frame time, so
stamps only grow and a gap of more than `brake.SEQUENCE_GAP_S` between runs makes every run a
new drive for the node's brake policy. At the base of the bags (1.7e9 s) the node's stamp
arithmetic (`stamp_ns * 1e-9`) is exact for half-second frames, so it brakes on the same times
as the in-process policy (frame time rounded to the millisecond).

Stale inputs: the simulator is not real time, and its pauses (environment creation between runs,
0.1-1 s; a busy machine) must not look like a dead planner. `node_process` therefore starts the
node with `timeout_s` = NODE_TIMEOUT_S (10 s), and a stale fault inside a run (no frame for that
long between two frames) is an error. Stale faults before a run's first frame (the node's
start-up, the gap between runs) are harmless: no simulation step runs then and the policy
restarts at the run anyway. Any other fault, or no status within `timeout_s`, is a RuntimeError
that names the stamp and what came instead; there is never a silent default.
"""
import time

from diagnostic_msgs.msg import DiagnosticArray
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import Image

from riskmonitor_ros import node_process as node_processes
from riskmonitor_ros import tokens
from riskmonitor_ros.brake import SEQUENCE_GAP_S
from riskmonitor_ros.inference import resolve_precision
from riskmonitor_bench.sim.generate import START_NS
from riskmonitor_bench.sim.planner import bf16_round

PLAN_TOPIC, MOTION_TOPIC = '/planner/plan_token', '/planner/motion_tokens'
NODE_NAME = 'riskmonitor'
STATUS_TIMEOUT_S = 5.0  # a frame takes a few ms: 5 s without its status is a broken link
NODE_TIMEOUT_S = 10.0  # the node's stale timeout_s in the loop, see the module docstring
RUN_PERIOD_S = 60  # run k starts at base + k * period; runs last at most 15 s
NS = 1_000_000_000


class FrameClock:
    """Stamps of sim frames: run k's frame at time t is base + k * period + t, in nanoseconds."""

    def __init__(self, base_ns=START_NS, run_period_s=RUN_PERIOD_S):
        self.base_ns, self.period_ns = int(base_ns), int(run_period_s) * NS
        self.run = -1  # index of the current run; -1 before the first

    def start_run(self):
        """Begin the next run (a new drive for the node's brake policy)."""
        self.run += 1

    def stamp_ns(self, time_s):
        """Return the stamp of the current run's frame at sim time `time_s` (seconds)."""
        if self.run < 0:
            raise RuntimeError('FrameClock.stamp_ns before start_run')
        # Sim time adds up 0.1 s steps; rounding to the millisecond keeps frames exact.
        offset_ns = round(time_s, 3) * NS
        if not 0 <= offset_ns <= self.period_ns - 2 * SEQUENCE_GAP_S * NS:
            raise ValueError(f'frame time {time_s} s outside [0, {self.period_ns / NS - 2} s]: '
                             'runs would not be separate drives; raise run_period_s')
        return self.base_ns + self.run * self.period_ns + int(round(offset_ns))


def node_params(checkpoint, threshold=None, brake_settings=None, timeout_s=NODE_TIMEOUT_S,
                threads=1):
    """Return riskmonitor_node's parameters for a checkpoint and the brake settings to test."""
    # The in-process policy's precision (policies.RiskMonitorPolicy), not the node's timed auto:
    # both sides of the closed loop's comparison compute alike.
    params = {'checkpoint': str(checkpoint), 'timeout_s': float(timeout_s),
              'threads': int(threads), 'precision': resolve_precision('auto', 'cpu')}
    if brake_settings is not None:
        params.update(hysteresis=float(brake_settings.hysteresis),
                      engage_frames=int(brake_settings.engage_frames),
                      min_hold_s=float(brake_settings.min_hold_s),
                      sequence_gap_s=float(brake_settings.sequence_gap_s))
    if threshold is not None:
        params['threshold'] = float(threshold)
    return params


def node_process(checkpoint, domain_id, threshold=None, brake_settings=None,
                 timeout_s=NODE_TIMEOUT_S, plan_topic=PLAN_TOPIC, motion_topic=MOTION_TOPIC,
                 threads=1, log_path=None):
    """Run riskmonitor_node on the planner topics for the duration of a with block."""
    return node_processes.node_process(
        domain_id, params=node_params(checkpoint, threshold, brake_settings, timeout_s, threads),
        remaps={'plan_token': plan_topic, 'motion_tokens': motion_topic}, log_path=log_path)


class RosBrakeSource:
    """Brake source for run_episode: publish each frame's tokens, return the node's brake.

    `.risks` and `.brakes` hold the current run's per-frame history (as RiskMonitorPolicy's),
    `.stamps_ns` its frame stamps and `.round_trip_ms` the time from publishing a frame to its
    status. A new run starts at frame 0 or after `reset()`.
    """

    def __init__(self, domain_id, plan_topic=PLAN_TOPIC, motion_topic=MOTION_TOPIC,
                 node_name=NODE_NAME, timeout_s=STATUS_TIMEOUT_S, clock=None, node=None,
                 qos_depth=10):
        self.timeout_s, self.node_name = float(timeout_s), node_name
        self.clock = clock or FrameClock()
        self.process = node  # an optional NodeProcess: its exit and log explain a failure
        self.status_topic = f'/{node_name}/status'
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = Node('riskmonitor_sim_brake', context=self.context)
        self.plan_pub = self.node.create_publisher(Image, plan_topic, qos_depth)
        self.motion_pub = self.node.create_publisher(Image, motion_topic, qos_depth)
        self.status_sub = self.node.create_subscription(
            DiagnosticArray, self.status_topic, self._on_status, qos_depth)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics, 10)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.node_counters = {}  # the node's last /diagnostics values
        self._statuses = {}  # stamp_ns -> values of frame statuses not yet consumed
        self._faults = []  # (fault, message) received since the current frame was published
        self._new_run = True
        self.reset()

    def reset(self):
        """Start a new run: clear the history; the next frame begins a new drive."""
        self._new_run = True
        self.risks: list[float] = []
        self.brakes: list[bool] = []
        self.stamps_ns: list[int] = []
        self.round_trip_ms: list[float] = []

    def _on_status(self, msg):
        values = {kv.key: kv.value for kv in msg.status[0].values}
        if 'fault' in values:
            self._faults.append((values['fault'], msg.status[0].message))
        else:
            self._statuses[tokens.stamp_to_ns(msg.header.stamp)] = values

    def _on_diagnostics(self, msg):
        status = msg.status[0]
        if status.name == f'{self.node_name}: monitor':
            self.node_counters = {kv.key: kv.value for kv in status.values}

    def _check_node(self, what):
        if self.process is not None and self.process.exited() is not None:
            raise RuntimeError(f'riskmonitor_node exited with code {self.process.exited()} '
                               f'{what}; its log ends:\n{self.process.log_tail()}')

    def wait_for_node(self, timeout_s=60.0):
        """Wait until the node's token subscriptions, its status and diagnostics are matched."""
        deadline = time.monotonic() + timeout_s
        while not (self.plan_pub.get_subscription_count() and
                   self.motion_pub.get_subscription_count() and
                   self.status_sub.get_publisher_count() and self.node_counters):
            self._check_node('at start-up')
            if time.monotonic() > deadline:
                raise RuntimeError(f'riskmonitor_node did not appear on the ROS graph within '
                                   f'{timeout_s} s (token subscribers, {self.status_topic}, '
                                   '/diagnostics)')
            self.executor.spin_once(timeout_sec=0.05)

    def __call__(self, out, context):
        if context.frame == 0 or self._new_run:
            self.reset()
            self.clock.start_run()
            self._new_run = False
        stamp_ns = self.clock.stamp_ns(context.time_s)
        first = not self.stamps_ns
        self._faults.clear()
        start = time.monotonic()
        self.plan_pub.publish(tokens.array_to_image(bf16_round(out.plan_token), stamp_ns))
        self.motion_pub.publish(tokens.array_to_image(bf16_round(out.motion_tokens), stamp_ns))
        values = self._wait_for_status(stamp_ns, context.frame, first)
        risk, brake = float(values['risk']), values['brake'] == 'true'
        self.round_trip_ms.append((time.monotonic() - start) * 1e3)
        self.stamps_ns.append(stamp_ns)
        self.risks.append(risk)
        self.brakes.append(brake)
        return brake

    def _wait_for_status(self, stamp_ns, frame, first):
        where = (f'frame {frame} of run {self.clock.run}, stamp {stamp_ns} ns '
                 f'({stamp_ns / NS:.3f} s)')
        deadline = time.monotonic() + self.timeout_s
        while stamp_ns not in self._statuses:
            # Stale before a run's first frame is the pause between runs; anything else fails.
            faults = [f for f in self._faults if not (first and f[0] == 'stale')]
            if faults:
                raise RuntimeError(f'riskmonitor_node sent a fault status instead of the status '
                                   f'of {where}: {faults[0][0]}: {faults[0][1]}')
            self._check_node(f'while waiting for the status of {where}')
            if time.monotonic() > deadline:
                raise RuntimeError(f'no status from riskmonitor_node on {self.status_topic} '
                                   f'within {self.timeout_s} s for {where}; '
                                   f'instead: {self._describe_others(stamp_ns)}')
            self.executor.spin_once(timeout_sec=0.01)
        values = self._statuses.pop(stamp_ns)
        self._statuses.clear()  # older stamps are answered or lost; they never count later
        return values

    def _describe_others(self, stamp_ns):
        others = [f'status of stamp {s} ns' for s in sorted(self._statuses)]
        others += [f'{fault} fault ({message})' for fault, message in self._faults]
        return ', '.join(others) if others else 'nothing'

    def close(self):
        """Shut the executor down, destroy the node and shut the ROS context down."""
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
