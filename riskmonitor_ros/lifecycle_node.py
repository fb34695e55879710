"""riskmonitor_lifecycle_node: riskmonitor_node as a managed (lifecycle) node, as Nav2's
collision monitor is.

The same monitor (node.MonitorCore), its work split over the standard lifecycle transitions:

- configure: parameters, the checkpoint loaded and warmed (a first inference of every shape
  the backend times), the outputs, `~/enable` and the timers; /diagnostics says WARN
  'inactive'. A bad checkpoint or parameter fails the transition (the node stays
  unconfigured, the reason logged).
- activate: subscribes to the planner's topics and scores.
- deactivate: unsubscribes, publishes one released brake and warning, WARN 'inactive'.
- cleanup: the outputs, service and timers destroyed and the model freed: back to unconfigured.
- shutdown: from any state, as cleanup.

With the `autostart` parameter (default false) the node configures and activates itself at
start, like Nav2's lifecycle manager with autostart; otherwise a lifecycle manager or
`ros2 lifecycle set /riskmonitor configure` does it through the node's lifecycle services
(`~/change_state`, `~/get_state`, ...).
"""
import sys
import traceback

from rcl_interfaces.msg import ParameterDescriptor
import rclpy
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn

from riskmonitor_ros.checkpoint import CheckpointError
from riskmonitor_ros.node import MonitorCore, spin


class ManagedRiskMonitorNode(MonitorCore, LifecycleNode):
    """riskmonitor_node's monitor on a lifecycle node."""

    def __init__(self, **kwargs):
        super().__init__('riskmonitor', **kwargs)
        self.inputs, self.configured = [], False
        self.autostart = self.declare_parameter(
            'autostart', False, ParameterDescriptor(
                description='configure and activate at start', read_only=True)).value
        if self.autostart:
            self.trigger_configure()
            if self.configured:
                self.trigger_activate()

    def on_configure(self, state):
        try:
            self._configure()
        except (CheckpointError, ValueError) as err:
            self.get_logger().error(f'configure failed: {err}')
            return TransitionCallbackReturn.FAILURE
        except Exception:  # noqa: B902 (rclpy would turn it into a silent ERROR transition)
            self.get_logger().error(f'configure failed:\n{traceback.format_exc()}')
            return TransitionCallbackReturn.ERROR
        self.configured = True
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state):
        self._activate()
        self.get_logger().info('active: scoring the planner\'s frames')
        return super().on_activate(state)

    def on_deactivate(self, state):
        self._deactivate('inactive')
        self.get_logger().warn('inactive: brake released, not scoring')
        return super().on_deactivate(state)

    def on_cleanup(self, state):
        self._cleanup()
        self.configured = False
        self.get_logger().info('unconfigured: model freed')
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state):
        if self.inputs:
            self._deactivate('inactive')
        if self.configured:
            self._cleanup()
            self.configured = False
        return TransitionCallbackReturn.SUCCESS


def main(args=None):
    """Run the managed node until shutdown; return the exit code."""
    rclpy.init(args=args)
    spin(ManagedRiskMonitorNode())
    return 0


if __name__ == '__main__':
    sys.exit(main())
