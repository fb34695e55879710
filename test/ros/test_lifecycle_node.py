"""riskmonitor_lifecycle_node through its lifecycle services, over real rclpy: configure loads
the model and makes the outputs, activate scores, deactivate releases the brake, cleanup frees
it all, and autostart does the first two itself."""
from pathlib import Path
import sys

from diagnostic_msgs.msg import DiagnosticArray
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState
from ros_harness import (Client, controlled_checkpoint, motion_tokens, MOTION_TOPIC,
                         next_domain_id, PLAN_TOPIC, plan_token, publish_frame, stamp)
from sensor_msgs.msg import Image
from std_msgs.msg import Bool

from riskmonitor_ros.node_process import NodeProcess

NODE = '/riskmonitor'
COMMAND = [sys.executable, '-m', 'riskmonitor_ros.lifecycle_node']


class Managed:
    """The managed node in its own process, and a client with its lifecycle services."""

    def __init__(self, tmp_path, **params):
        self.domain = next_domain_id()
        Path(tmp_path).mkdir(parents=True, exist_ok=True)
        ckpt = params.pop('checkpoint', None) or controlled_checkpoint(
            Path(tmp_path) / 'ctl.safetensors')
        self.process = NodeProcess(
            self.domain, params={'checkpoint': str(ckpt), 'timeout_s': 30.0, **params},
            remaps={'plan_token': PLAN_TOPIC, 'motion_tokens': MOTION_TOPIC},
            log_path=Path(tmp_path) / 'managed.log', command=COMMAND)
        self.client = Client(self.domain)
        self.brake = self.client.record(Bool, f'{NODE}/brake')
        self.diag = self.client.record(DiagnosticArray, '/diagnostics')
        node = self.client.node
        self.change = node.create_client(ChangeState, f'{NODE}/change_state')
        self.get = node.create_client(GetState, f'{NODE}/get_state')
        self.plan_pub = node.create_publisher(Image, PLAN_TOPIC, 10)
        self.motion_pub = node.create_publisher(Image, MOTION_TOPIC, 10)
        assert self.client.spin_until(lambda: self.change.service_is_ready()
                                      and self.get.service_is_ready(), 30), self.process.log()

    def call(self, client, request):
        future = client.call_async(request)
        assert self.client.spin_until(future.done, 60), self.process.log()
        return future.result()

    def state(self):
        return self.call(self.get, GetState.Request()).current_state.label

    def transition(self, transition_id):
        request = ChangeState.Request()
        request.transition.id = transition_id
        return self.call(self.change, request).success

    def brake_publishers(self):
        return self.client.node.count_publishers(f'{NODE}/brake')

    def last_diag(self, after=0):
        assert self.client.spin_until(lambda: len(self.diag) > after, 5), self.process.log()
        return self.diag[-1][1].status[0]

    def close(self):
        self.client.close()
        return self.process.stop()


def test_lifecycle_transitions_load_score_release_and_free(tmp_path):
    m = Managed(tmp_path)
    try:
        assert m.state() == 'unconfigured' and m.brake_publishers() == 0
        assert m.transition(Transition.TRANSITION_CONFIGURE)
        assert m.state() == 'inactive'
        assert m.client.spin_until(lambda: m.brake_publishers() == 1, 10)
        assert m.last_diag().message == 'inactive'
        assert m.plan_pub.get_subscription_count() == 0  # not listening yet

        assert m.transition(Transition.TRANSITION_ACTIVATE) and m.state() == 'active'
        assert m.client.spin_until(lambda: m.plan_pub.get_subscription_count() == 1
                                   and m.motion_pub.get_subscription_count() == 1, 10)
        i = 0
        while not (m.brake and m.brake[-1][1].data is True) and i < 50:
            publish_frame(m.plan_pub, m.motion_pub, stamp(i), plan_token(True), motion_tokens(1))
            m.client.spin_for(0.1)
            i += 1
        assert m.brake and m.brake[-1][1].data is True, m.process.log()
        seen = len(m.diag)
        assert m.client.spin_until(lambda: len(m.diag) > seen and
                                   m.diag[-1][1].status[0].message == 'ok', 5)

        assert m.transition(Transition.TRANSITION_DEACTIVATE) and m.state() == 'inactive'
        assert m.client.spin_until(lambda: m.brake[-1][1].data is False, 5)  # released
        assert m.client.spin_until(lambda: m.plan_pub.get_subscription_count() == 0, 10)
        assert m.last_diag(len(m.diag)).message == 'inactive'

        assert m.transition(Transition.TRANSITION_CLEANUP) and m.state() == 'unconfigured'
        assert m.client.spin_until(lambda: m.brake_publishers() == 0, 10)  # outputs gone

        # Configured and activated again, it scores again (its parameters kept).
        assert m.transition(Transition.TRANSITION_CONFIGURE)
        assert m.transition(Transition.TRANSITION_ACTIVATE) and m.state() == 'active'
        assert m.client.spin_until(lambda: m.plan_pub.get_subscription_count() == 1, 10)
        count = len(m.brake)
        for j in range(i, i + 50):
            publish_frame(m.plan_pub, m.motion_pub, stamp(j), plan_token(False),
                          motion_tokens(1))
            if m.client.spin_until(lambda: len(m.brake) > count, 0.1):
                break
        assert len(m.brake) > count and m.brake[-1][1].data is False
    finally:
        assert m.close() == 0, m.process.log()


def test_autostart_activates_and_a_bad_checkpoint_fails_configure(tmp_path):
    m = Managed(tmp_path / 'a', autostart=True)
    try:
        assert m.state() == 'active'
        assert m.client.spin_until(lambda: m.plan_pub.get_subscription_count() == 1, 10)
    finally:
        assert m.close() == 0
    bad = tmp_path / 'bad.safetensors'
    bad.write_bytes(b'not a checkpoint')
    m = Managed(tmp_path / 'b', checkpoint=bad)
    try:
        assert not m.transition(Transition.TRANSITION_CONFIGURE)
        assert m.state() == 'unconfigured' and m.brake_publishers() == 0
        assert 'configure failed' in m.process.log() and 'bad.safetensors' in m.process.log()
    finally:
        assert m.close() == 0, m.process.log()
