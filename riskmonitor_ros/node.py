"""riskmonitor_node: pair the planner's token topics per frame, score them, publish risk and brake.

Thin glue: validation (tokens), pairing (pairing), scoring (scorer) and the brake policy (brake)
are ROS-free modules the offline tools share. The watchdog and the diagnostics run on a steady
clock, so a sim-time jump or a paused bag cannot stall the fail-safe.
"""
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
from rcl_interfaces.msg import SetParametersResult
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException
from rclpy.impl.implementation_singleton import rclpy_implementation
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Image
from std_msgs.msg import Bool, Float32
from std_srvs.srv import SetBool

from riskmonitor_ros import fusion, tokens
from riskmonitor_ros.brake import BrakePolicy
from riskmonitor_ros.checkpoint import CheckpointError
from riskmonitor_ros.monitor_state import MonitorState
from riskmonitor_ros.node_params import declare_parameters, FAULT_ACTIONS, RUNTIME
from riskmonitor_ros.pairing import ExtrasJoiner, FramePairer, MOTION, PLAN
from riskmonitor_ros.frame_scorer import RiskScorer
from riskmonitor_ros import status as status_msgs

RCLError = rclpy_implementation.RCLError  # as rclpy's own modules name it
RELIABILITY = {'reliable': ReliabilityPolicy.RELIABLE,
               'best_effort': ReliabilityPolicy.BEST_EFFORT}
DURABILITY = {'transient_local': DurabilityPolicy.TRANSIENT_LOCAL,
              'volatile': DurabilityPolicy.VOLATILE}


class MonitorCore:
    """The monitor's work on an rclpy node, in the steps of a managed node's life.

    configure: parameters, the checkpoint loaded and warmed, the policies, the outputs, the
    ~/enable service and the timers; activate: the input subscriptions, scoring on;
    deactivate: the subscriptions gone, one released brake, diagnostics WARN; cleanup: the
    outputs and timers gone, the model freed. RiskMonitorNode runs configure and activate at
    once; lifecycle_node.ManagedRiskMonitorNode runs each on its lifecycle transition.
    """

    def _configure(self):
        params = declare_parameters(self, load_scorer=self._load_scorer)
        self.p = params
        self.policy = BrakePolicy(params.brake_settings())
        self.warning_policy = BrakePolicy(params.warning_settings())
        horizons = self.scorer.horizons_s
        self.brake_horizon = (None if not params.brake_horizon_s else  # index, None: the plan
                              min(range(len(horizons)),
                                  key=lambda i: abs(horizons[i] - params.brake_horizon_s)))
        self.pairer = FramePairer(slop_ns=int(params.slop_s * 1e9),
                                  expiry_s=params.unmatched_expiry_s)
        # The fused monitor: token frames wait for the planner's geometry of their stamp.
        self.fusion = self.scorer.record.fusion if params.geometry_inputs != 'off' else None
        self.joiner = None if self.fusion is None else ExtrasJoiner(
            fusion.KINDS, slop_ns=int(params.slop_s * 1e9), wait_s=params.geometry_wait_s,
            expiry_s=params.unmatched_expiry_s)
        self.state = MonitorState(self.scorer.n_members, time.monotonic())
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.qos = QoSProfile(depth=params.qos_depth,
                              reliability=RELIABILITY[params.qos_reliability])
        self.geometry_topics = {k: self.resolve_topic_name(k) for k in fusion.KINDS}
        self.geometry_published = False
        self.inputs = []  # the subscriptions, made by _activate
        qos = self.qos
        self.risk_pub = self.create_publisher(Float32, '~/risk', qos)
        safety = QoSProfile(
            depth=params.brake_qos_depth, history=HistoryPolicy.KEEP_LAST,
            reliability=RELIABILITY[params.brake_qos_reliability],
            durability=DURABILITY[params.brake_qos_durability])
        self.brake_pub = self.create_publisher(Bool, '~/brake', safety)
        self.warning_pub = self.create_publisher(Bool, '~/warning', safety)
        self.rate_check = (status_msgs.RateCheck(params.expected_rate_hz, params.rate_tolerance,
                                                 params.rate_window_s)
                           if params.expected_rate_hz > 0 else None)
        self.horizons_pub = (self.create_publisher(Image, '~/risk_horizons', qos) if horizons
                             else None)
        self.status_pub = self.create_publisher(DiagnosticArray, '~/status', qos)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.enable_srv = self.create_service(SetBool, '~/enable', self._on_enable)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.timers_ = [self.create_timer(1.0 / params.stale_rate_hz, self._on_watchdog,
                                          clock=steady),
                        self.create_timer(1.0, self._on_diagnostics, clock=steady)]
        if self.joiner:  # releases the frames whose geometry did not come in time
            self.timers_.append(self.create_timer(max(params.geometry_wait_s / 2, 0.005),
                                                  self._on_geometry_wait, clock=steady))
        self.state.set_enabled(False, time.monotonic(), 'inactive')  # until _activate
        self.get_logger().info(
            f'{self.scorer.path.name}: {self.scorer.record.config.model} x'
            f'{self.scorer.n_members}, d {self.scorer.d}, N_m {self.scorer.n_modes}, '
            f'{self.scorer.describe()}, '
            f'{"calibrated" if self.scorer.record.calibration else "uncalibrated"}, '
            f'threshold {params.threshold:.3f} ({params.threshold_mode}), warning '
            f'{params.warning_threshold:.3f}, horizons '
            f'{", ".join(f"{h:g}" for h in horizons) or "none"} s, brake on '
            + ('the whole plan' if self.brake_horizon is None
               else f'the {horizons[self.brake_horizon]:g} s horizon')
            + ('' if self.fusion is None else
               f'; fused with the planner\'s geometry (threshold {params.fused_threshold:.3f}, '
               f'geometry_inputs {params.geometry_inputs})'))

    def _activate(self):
        qos = self.qos
        self.inputs = [
            self.create_subscription(Image, 'plan_token', lambda m: self._on_token(PLAN, m), qos),
            self.create_subscription(Image, 'motion_tokens',
                                     lambda m: self._on_token(MOTION, m), qos)]
        for kind in (fusion.KINDS if self.joiner else ()):
            self.inputs.append(self.create_subscription(
                Image, kind, lambda m, k=kind: self._on_geometry(k, m), qos))
        # A token frame waits for geometry only while something publishes it (checked at 1 Hz):
        # a fused checkpoint next to a stack without those topics adds no latency.
        self.geometry_published = self._geometry_publishers()
        self._restart(True)

    def _deactivate(self, reason='inactive'):
        for subscription in self.inputs:
            self.destroy_subscription(subscription)
        self.inputs = []
        self._restart(False, reason)

    def _cleanup(self):
        for timer in self.timers_:
            self.destroy_timer(timer)
        for pub in (self.risk_pub, self.brake_pub, self.warning_pub, self.horizons_pub,
                    self.status_pub, self.diag_pub):
            if pub is not None:
                self.destroy_publisher(pub)
        self.destroy_service(self.enable_srv)
        self.remove_on_set_parameters_callback(self._on_set_parameters)
        self.timers_, self.scorer = [], None  # the model is freed with its last reference

    def _restart(self, enabled, reason='disabled'):
        """Enable or disable scoring: pairing, policies and the stale clock restart; disabling
        publishes one released brake and warning."""
        self.state.set_enabled(enabled, time.monotonic(), reason)
        self.pairer.reset()
        if self.joiner:
            self.joiner.reset()
        self.policy.reset()
        self.warning_policy.reset()
        if not enabled:
            self.brake_pub.publish(Bool(data=False))
            self.warning_pub.publish(Bool(data=False))

    def _load_scorer(self, path, device, threads, precision, backend):
        self.scorer = RiskScorer(path, device, threads, precision, backend)
        return self.scorer

    def _on_token(self, kind, msg):
        now = time.monotonic()
        if not self.state.enabled:
            return
        if kind == PLAN and self.rate_check is not None:
            self.state.on_plan_message(now, self.rate_check.window_s)
        try:
            payload = self._validate(kind, msg)
        except tokens.TokenContractError as err:
            self._on_rejected(err, now)
            return
        frame = self.pairer.add(kind, tokens.stamp_to_ns(msg.header.stamp), payload, now)
        if frame is None:
            return
        if self.joiner is None:
            self._score(*frame, received_s=now)
        elif not self.geometry_published and self.p.geometry_inputs == 'auto':
            # Nobody publishes geometry: take what is here, do not wait.
            self._score_joined(self.joiner.add_frame(*frame, now, wait_s=0.0), now)
        else:
            self._score_joined(self.joiner.add_frame(*frame, now), now)

    def _geometry_publishers(self):
        return self.joiner is not None and all(
            self.count_publishers(topic) > 0 for topic in self.geometry_topics.values())

    def _on_geometry(self, kind, msg):
        now = time.monotonic()
        if not self.state.enabled:
            return
        try:
            array = tokens.image_to_array(msg, self.geometry_topics[kind])
        except tokens.TokenContractError as err:
            self._on_rejected(err, now)
            return
        self._score_joined(self.joiner.add_extra(kind, tokens.stamp_to_ns(msg.header.stamp),
                                                 array, now), now)

    def _on_geometry_wait(self):
        if self.state.enabled:
            now = time.monotonic()
            self._score_joined(self.joiner.expire(now), now)

    def _score_joined(self, frames, now):
        """Score frames joined with their geometry, or without it as geometry_inputs says."""
        for frame in frames:
            geometry = None
            try:
                if frame.missing and self.p.geometry_inputs == 'required':
                    raise tokens.TokenContractError(
                        f'no {", ".join(frame.missing)} within geometry_wait_s = '
                        f'{self.p.geometry_wait_s} s (geometry_inputs = required)',
                        self.geometry_topics[frame.missing[0]], frame.stamp_ns,
                        reason='missing_geometry')
                if not frame.missing:
                    geometry = fusion.check_geometry(
                        frame.extras, self.scorer.n_modes, frame.stamp_ns, self.geometry_topics,
                        n_agents=frame.motion.shape[0])
            except tokens.TokenContractError as err:
                self._on_rejected(err, now)
                continue
            self._score(frame.stamp_ns, frame.plan, frame.motion, now, geometry)

    def _validate(self, kind, msg):
        topic = self.resolve_topic_name(kind)
        if kind == PLAN:
            return tokens.plan_token_from_image(msg, self.scorer.d, topic)
        motion = tokens.motion_tokens_from_image(msg, self.scorer.d, self.scorer.n_modes, topic)
        if motion.shape[0] > self.p.max_agents:
            raise tokens.TokenContractError(
                f'{motion.shape[0]} agents, over max_agents = {self.p.max_agents}', topic,
                tokens.stamp_to_ns(msg.header.stamp), reason='too_large')
        return motion

    def _score(self, stamp_ns, plan, motion, received_s, geometry=None):
        risk, members, horizons = self.scorer.score_all(plan, motion)
        token_risk, inputs, threshold = risk, None, None
        if self.fusion is not None:  # say what scored the frame: never mixed silently
            inputs = 'tokens'
            if geometry is not None:
                risk = float(self.fusion.score(np.array([token_risk]), [geometry])[0])
                inputs, threshold = 'tokens+geometry', self.p.fused_threshold
        now = time.monotonic()
        if self.brake_horizon is None:
            brake = self.policy.update(risk, stamp_ns * 1e-9, threshold)  # frame stamps
        else:  # graded: the tokens' horizon risk, at the tokens' threshold
            brake = self.policy.update(float(horizons[self.brake_horizon]), stamp_ns * 1e-9)
        warning = self.warning_policy.update(risk, stamp_ns * 1e-9, threshold)
        latency_ms = (now - received_s) * 1e3
        age_ms = (self.get_clock().now().nanoseconds - stamp_ns) * 1e-6
        self.brake_pub.publish(Bool(data=brake))  # first: what a vehicle acts on
        self.warning_pub.publish(Bool(data=warning))
        self.risk_pub.publish(Float32(data=risk))
        if self.horizons_pub is not None:
            self.horizons_pub.publish(tokens.array_to_image(
                np.asarray(horizons, np.float32)[None], stamp_ns))
        shift = self.scorer.shift_score(plan, motion)
        shifted = self.scorer.is_shifted(shift)
        self.state.on_scored(now, latency_ms, shifted)
        self.status_pub.publish(status_msgs.frame_status(
            self.get_name(), stamp_ns, risk, members, brake,
            self.policy.settings.threshold if threshold is None else threshold,
            latency_ms, age_ms, shift, shifted, warning,
            tuple(zip(self.scorer.horizons_s, horizons)), inputs, token_risk))

    def _on_rejected(self, err, now):
        self.state.on_rejected(err.reason, now)
        self.get_logger().warn(str(err), throttle_duration_sec=1.0)
        if self.p.on_invalid == 'brake':
            self._publish_fault('invalid', str(err))

    def _on_watchdog(self):
        now = time.monotonic()
        self.pairer.expire(now)
        if not self.state.enabled or not self.state.is_stale(now, self.p.timeout_s):
            return
        if self.state.enter_stale():
            self.get_logger().error(f'no complete frame for over {self.p.timeout_s} s: inputs '
                                    f'are stale, on_stale = {self.p.on_stale}')
        self._publish_fault('stale', f'no complete frame for {self.p.timeout_s} s')

    def _publish_fault(self, fault, message):
        action = self.p.on_stale if fault == 'stale' else self.p.on_invalid
        if action == 'brake':
            brake = True
        elif action == 'release':
            brake = False
        else:  # hold (stale) or ignore (invalid): keep the last command
            brake = self.policy.braking
        self.brake_pub.publish(Bool(data=brake))
        self.warning_pub.publish(Bool(data=brake))  # a fault that brakes warns too
        self.status_pub.publish(status_msgs.fault_status(
            self.get_name(), self.get_clock().now().nanoseconds, fault, message, brake,
            self.policy.settings.threshold))

    def _on_diagnostics(self):
        if self.joiner is not None:
            self.geometry_published = self._geometry_publishers()
        self.state.expired = self.pairer.counters
        self.diag_pub.publish(status_msgs.aggregate_status(
            self.get_name(), self.get_clock().now().nanoseconds, self.state, self.p.timeout_s,
            time.monotonic(), rate=self.rate_check))

    def _on_enable(self, request, response):
        if not self.inputs:  # a managed node, inactive: its lifecycle decides
            response.success = False
            response.message = 'the node is inactive: activate it through its lifecycle'
            return response
        self._restart(bool(request.data))
        response.success = True
        response.message = 'monitor enabled' if request.data else 'monitor disabled'
        self.get_logger().info(response.message)
        return response

    def _on_set_parameters(self, parameters):
        values = {p.name: p.value for p in parameters}
        read_only = sorted(set(values) - set(RUNTIME))
        if read_only:
            return SetParametersResult(successful=False,
                                       reason=f'{", ".join(read_only)} cannot change at runtime')
        merged = {**self.p.runtime_values(), **values}
        if merged['on_stale'] not in FAULT_ACTIONS['on_stale']:
            return SetParametersResult(successful=False, reason='on_stale must be one of '
                                       f'{FAULT_ACTIONS["on_stale"]}')
        if merged['on_invalid'] not in FAULT_ACTIONS['on_invalid']:
            return SetParametersResult(successful=False, reason='on_invalid must be one of '
                                       f'{FAULT_ACTIONS["on_invalid"]}')
        if not merged['timeout_s'] > 0:
            return SetParametersResult(successful=False, reason='timeout_s must be > 0')
        try:
            settings = self.p.brake_settings(merged)
            warning = self.p.warning_settings(merged)
        except ValueError as err:
            return SetParametersResult(successful=False, reason=str(err))
        self.p.update(values)
        self.policy.settings = settings
        self.warning_policy.settings = warning
        return SetParametersResult(successful=True)


class RiskMonitorNode(MonitorCore, Node):
    """Publish the collision risk and a brake command for every planner frame."""

    def __init__(self, **kwargs):
        super().__init__('riskmonitor', **kwargs)
        self._configure()
        self._activate()


def main(args=None):
    """Run the node until shutdown; return the exit code (1 on a bad checkpoint)."""
    rclpy.init(args=args)
    try:
        node = RiskMonitorNode()
    except (CheckpointError, ValueError) as err:
        rclpy.logging.get_logger('riskmonitor').fatal(str(err))
        rclpy.try_shutdown()
        return 1
    except KeyboardInterrupt:  # Ctrl-C while starting: a stop, as in spin
        rclpy.try_shutdown()
        return 0
    spin(node)
    return 0


def spin(node):
    """Spin a node until Ctrl-C or shutdown, then destroy it and shut rclpy down."""
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RCLError:
        # Ctrl-C shuts the context down from the signal handler: a callback that was publishing
        # then (the stale watchdog) fails with "publisher's context is invalid". A stop, not
        # a failure; any other RCLError, while the context is still up, is one.
        if rclpy.ok(context=node.context):
            raise
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main())
