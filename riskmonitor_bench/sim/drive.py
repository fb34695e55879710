"""The benchmark world as a live ROS planner: scenes in real time, tokens through the tap.

`riskmonitor sim drive` (and the `riskmonitor_sim_planner` executable of the launch file
`planner_with_monitor_launch.py`; both in cli/sim.py) drives benchmark scenes at a fixed rate of
the wall clock, as a planner stack runs: every 0.5 s of simulated time the planner perceives,
plans and publishes its plan token and motion tokens (and its explicit outputs: waypoints,
agents' trajectories, mode scores, boxes) through riskmonitor_ros.planner_tap, hooked into the
planner's own modules, stamped with the frame's time. Between frames the ego tracks the plan at
10 Hz and, at each of those control steps, obeys the latest command on the monitor's `~/brake`,
as a controller does: a brake that arrives 5 ms after the frame applies from the next 0.1 s
step. A loop that cannot keep to the clock (a rate too high for the machine) runs its steps
late, and the summary says how late (step_late_ms); the monitor's answers then lag the simulated
time.

Frame stamps are the wall-clock time the scene started plus the simulated time, so at --rate 1
they are the wall clock and at other rates the brake policy's times (hold, sequences) stay
those of the scene. Scenes are separated by a pause of SCENE_GAP_S (2 s, of simulated time)
in the stamps and on the clock, over the node's sequence_gap_s, so the monitor's brake policy
restarts at each. With --with-monitor the command starts riskmonitor_node itself, on the same
ROS domain, and stops it at the end.

The only other module of sim/ that imports ROS is ros_brake (the evaluation's closed loop,
which waits for the node's answer to every frame instead of running on the wall clock).
"""
from dataclasses import dataclass, field
import json
import sys
import time

import numpy as np


PLANNER_TOPICS = {'plan_token': '/planner/plan_token', 'motion_tokens': '/planner/motion_tokens',
                  'plan_waypoints': '/planner/plan_waypoints',
                  'agent_trajectories': '/planner/agent_trajectories',
                  'mode_scores': '/planner/mode_scores', 'agent_boxes': '/planner/agent_boxes'}
NODE = '/riskmonitor'
# Between two scenes, of the wall clock at --rate 1: over the node's sequence_gap_s (1 s), so
# its brake policy restarts at each scene.
SCENE_GAP_S = 2.0


@dataclass
class DriveResult:
    """One scene driven live."""

    scene: str
    kind: str
    seed: int
    frames: int = 0
    collided: bool = False
    collision_time_s: float | None = None
    brake_frames: int = 0  # frames after which the ego braked (at least one control step)
    brake_steps: int = 0  # 0.1 s control steps braked
    late_steps_ms: list = field(default_factory=list)  # how late each step ran on the clock

    def to_dict(self):
        late = np.asarray(self.late_steps_ms or [0.0])
        return {'scene': self.scene, 'scenario_type': self.kind, 'seed': self.seed,
                'frames': self.frames, 'collided': self.collided,
                'collision_time_s': self.collision_time_s, 'brake_frames': self.brake_frames,
                'brake_steps': self.brake_steps,
                'step_late_ms_p50': float(np.percentile(late, 50)),
                'step_late_ms_max': float(late.max())}


class LivePlanner:
    """The planner as a ROS node: publishes through a TokenTap, follows the monitor's brake."""

    def __init__(self, planner, domain_id, obey_brake=True, show=False, stream=sys.stdout):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        from rclpy.signals import SignalHandlerOptions
        from std_msgs.msg import Bool, Float32

        from riskmonitor_ros import bag
        from riskmonitor_ros.planner_tap import RosTokenPublisher, TokenTap
        from riskmonitor_bench.sim.planner import tap_points

        self.planner, self.obey_brake, self.show, self.stream = planner, obey_brake, show, stream
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = Node('sim_planner', context=self.context)
        topics = {getattr(bag, f'{k.upper()}_TOPIC'): v for k, v in PLANNER_TOPICS.items()}
        self.publisher = RosTokenPublisher(self.node, 10, topics)
        for topic in topics:  # all of them now, so the monitor sees the geometry publishers
            self.publisher.publisher(topic)
        self.tap = TokenTap(planner, **tap_points(planner.cfg), sink=self.publisher)
        # The node's default brake QoS (docs/node.md): the current command at once on joining.
        brake_qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                               durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.brake, self.risk, self.risks_received = False, None, 0
        self.brake_sub = self.node.create_subscription(
            Bool, f'{NODE}/brake', self._on_brake, brake_qos)
        self.risk_sub = self.node.create_subscription(Float32, f'{NODE}/risk', self._on_risk,
                                                      10)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def _on_brake(self, msg):
        self.brake = bool(msg.data)

    def _on_risk(self, msg):
        self.risk = float(msg.data)
        self.risks_received += 1

    def drain(self, timeout_s=2.0):
        """Wait (up to timeout_s) for the monitor's risk of every frame published, so that a
        monitor stopped next has answered them all."""
        deadline = time.monotonic() + timeout_s
        while self.risks_received < self.publisher.published and time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.01)

    def wait_for_monitor(self, timeout_s, process=None):
        """Wait until the monitor subscribes to the tokens and publishes its brake; False if it
        did not within timeout_s (the planner then drives without it)."""
        deadline = time.monotonic() + timeout_s
        plan_pub = self.publisher.publisher(next(iter(self.publisher.topics)))
        while time.monotonic() < deadline:
            if process is not None and process.exited() is not None:
                raise RuntimeError(f'riskmonitor_node exited with code {process.exited()}; its '
                                   f'log ends:\n{process.log_tail()}')
            if (self.brake_sub.get_publisher_count() and self.risk_sub.get_publisher_count()
                    and plan_pub.get_subscription_count()):
                return True
            self.executor.spin_once(timeout_sec=0.05)
        return False

    def spin_until(self, deadline):
        """Take the ROS callbacks (the brake, the risk) until the monotonic time `deadline`;
        those already waiting also when the deadline has passed (a late step)."""
        for _ in range(4):  # spin_once takes one callback: the brake and the risk of a frame
            self.executor.spin_once(timeout_sec=0.0)
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                return
            self.executor.spin_once(timeout_sec=min(left, 0.01))

    def drive(self, scene, seed, start_stamp_ns, rate, perception_cfg, controller_cfg):
        """Drive one scene in (scaled) real time; return its DriveResult."""
        from riskmonitor_bench.sim.controller import WaypointTracker
        from riskmonitor_bench.sim.episode import drive_interval, infer
        from riskmonitor_bench.sim.perception import Perceiver, to_ego_frame
        from riskmonitor_bench.sim.planner import featurize
        from riskmonitor_bench.sim.scenarios import SIM_DT_S
        from riskmonitor_bench.sim.world import World

        cfg = self.planner.cfg
        world = World(scene, seed)
        rng = np.random.default_rng([int(seed), 11])
        perceive = Perceiver(perception_cfg, np.random.default_rng([int(seed), 12]), cfg.step_s)
        tracker = WaypointTracker(controller_cfg, cfg.step_s)
        result = DriveResult(scene.name, scene.kind, int(seed))
        substeps = int(round(cfg.step_s / SIM_DT_S))
        self.brake, self.risk = False, None  # a new drive: the monitor's policy restarts too
        start = time.monotonic()
        for _ in range(int(round(scene.duration_s / cfg.step_s))):
            ego = world.ego
            perceived = perceive(world.agent_states(), ego.position, ego.heading, ego.speed, rng)
            route, _ = to_ego_frame(world.route_points(cfg.route_points, cfg.route_spacing_m),
                                    0.0, ego.position, ego.heading)
            inputs = featurize(perceived, ego.speed, world.target_speed, route)
            stamp_ns = start_stamp_ns + int(round(world.time * 1e9))
            with self.tap.frame(stamp_ns) as explicit:
                out = infer(self.planner, *inputs, perceived, world.time)
                explicit.update(plan_waypoints=out.plan_waypoints, trajectories=out.trajectories,
                                mode_scores=out.mode_scores, agent_boxes=out.agent_boxes)
            result.frames += 1
            tracker.set_plan(out.plan_waypoints, ego.position, ego.heading, world.time)
            braked = 0
            for _ in range(substeps):
                due = start + world.time / rate
                result.late_steps_ms.append(max(0.0, time.monotonic() - due) * 1e3)
                self.spin_until(due)
                brake = self.obey_brake and self.brake
                braked += brake
                crash = drive_interval(world, tracker, brake, 1)
                if crash is not None and not result.collided:
                    result.collided, result.collision_time_s = True, crash[0]
            result.brake_steps += braked
            result.brake_frames += int(braked > 0)
            if self.show:
                self._show(world, perceived, braked)
            if result.collided:
                break
        return result

    def _show(self, world, perceived, braked):
        ego = world.ego
        near = [np.hypot(*b[:2]) for b in perceived.boxes] if len(perceived.boxes) else []
        risk = '-' if self.risk is None else f'{self.risk:.3f}'
        print(f't {world.time:5.1f} s  speed {ego.speed:5.1f} m/s  nearest '
              + (f'{min(near):5.1f} m' if near else '    - m')
              + f'  agents {len(near):2d}  risk {risk}  brake '
              + ('ON ' if braked else 'off') + ('  COLLISION' if world.crashed else ''),
              file=self.stream, flush=True)

    def close(self):
        self.tap.close()
        self.executor.shutdown()
        self.node.destroy_node()
        import rclpy
        rclpy.try_shutdown(context=self.context)


def run(args, planner_path, perception):
    """Drive args.runs scenes live (the `sim drive` arguments) with the planner weights at
    planner_path under a PerceptionConfig; return the exit code."""
    import os

    from riskmonitor_ros import node_process
    from riskmonitor_bench.sim import generate, scenarios
    from riskmonitor_bench.sim.controller import ControllerConfig
    from riskmonitor_bench.sim.planner import load_planner

    import torch

    torch.set_num_threads(1)
    domain = args.domain_id if args.domain_id is not None else int(
        os.environ.get('ROS_DOMAIN_ID') or 0)
    planner, _ = load_planner(planner_path)
    specs = generate.run_specs(args.split, args.set_name, args.runs, args.seed)
    monitor = None
    if args.with_monitor:
        params = {'checkpoint': str(args.checkpoint)} if args.checkpoint else {}
        monitor = node_process.NodeProcess(
            domain, params=params, remaps={k: v for k, v in PLANNER_TOPICS.items()})
    live = LivePlanner(planner, domain, not args.no_brake, args.show)
    results = []
    try:
        if not live.wait_for_monitor(args.wait_s, monitor):
            print(f'riskmonitor sim drive: no monitor on {NODE}/brake after {args.wait_s} s: '
                  'driving without a brake', file=sys.stderr)
        last_ns = None
        for index, name, seed in specs:
            scene = scenarios.scene(name)
            if last_ns is not None:  # the pause between drives, on the clock and in stamps
                live.spin_until(time.monotonic() + SCENE_GAP_S / args.rate)
            stamp_ns = time.time_ns()
            if last_ns is not None:
                stamp_ns = max(stamp_ns, last_ns + int(SCENE_GAP_S * 1e9))
            print(f'run {index}: {name} ({scene.kind}), seed {seed}', flush=True)
            result = live.drive(scene, seed, stamp_ns, args.rate, perception, ControllerConfig())
            results.append(result)
            print(f'  {result.frames} frames, '
                  + (f'collided at {result.collision_time_s:.1f} s' if result.collided
                     else 'no collision')
                  + f', braked after {result.brake_frames} frame(s)', flush=True)
            last_ns = stamp_ns + int(result.frames * planner.cfg.step_s * 1e9)
        if monitor is not None:
            live.drain()
    except KeyboardInterrupt:
        print('riskmonitor sim drive: interrupted', file=sys.stderr)
    finally:
        live.close()
        if monitor is not None:
            code = monitor.stop()
            if code not in (0, -2):
                print(f'riskmonitor_node exited with {code}; its log ends:\n'
                      f'{monitor.log_tail()}', file=sys.stderr)
    summary = {'runs': [r.to_dict() for r in results], 'rate': args.rate,
               'collided': sum(r.collided for r in results),
               'frames': sum(r.frames for r in results), 'published': live.publisher.published}
    print(f'{len(results)} run(s), {summary["collided"]} collided, {summary["frames"]} frames '
          f'published')
    if args.json:
        args.json.write_text(json.dumps(summary, indent=2) + '\n')
    return 0 if len(results) == len(specs) else 130
