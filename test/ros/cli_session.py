"""The `riskmonitor` verbs as child processes on a test's own ROS domain, a client beside them.

Shared by the replay and record tests: a token bag writer, the session (client, child processes,
raw subscriptions, the replay's services) and the stamps of received Image bytes.
"""
import signal
import subprocess
import sys
import time

import numpy as np
from rclpy.qos import QoSProfile
from rclpy.serialization import deserialize_message
from ros_harness import Client, D, N_MODES, next_domain_id, ros_env
from sensor_msgs.msg import Image
from std_srvs.srv import Trigger

from riskmonitor_ros import bag, tokens

T0 = 1_700_000_000_000_000_000
PERIOD_NS = 100_000_000  # 10 Hz frames
FRAMES = 20
TOKEN_TOPICS = (bag.PLAN_TOKEN_TOPIC, bag.MOTION_TOKENS_TOPIC, bag.COLLISION_LOSS_TOPIC)
# Play once the plan token has a subscriber, then give the other topics' discovery 0.3 s.
WAIT = ('--wait-for', bag.PLAN_TOKEN_TOPIC, '--delay', '0.3')
# Play once every token topic has a subscriber (a recorder subscribes to each as it appears).
WAIT_ALL = ('--wait-for', *TOKEN_TOPICS, '--delay', '0')


def write_bag(path, frames=FRAMES, chunk_size=1024 * 1024, stamps=None, log_times=None):
    """Write a token bag of frames (plan, motion, loss); stamps and log times default to 10 Hz."""
    rng = np.random.default_rng(0)
    stamps = [T0 + i * PERIOD_NS for i in range(frames)] if stamps is None else stamps
    log_times = stamps if log_times is None else log_times
    with bag.BagWriter(path, custom_data={'riskmonitor.n_modes': str(N_MODES)},
                       chunk_size=chunk_size) as writer:
        for i, (stamp, log_time) in enumerate(zip(stamps, log_times)):
            writer.write_frame(stamp, {
                bag.PLAN_TOKEN_TOPIC: rng.normal(size=(1, D)),
                bag.MOTION_TOKENS_TOPIC: rng.normal(size=((i % 3) * N_MODES, D)),
                bag.COLLISION_LOSS_TOPIC: [[float(i % 4 == 0)]],
            }, log_time_ns=log_time)
    return path


def stamp_of(data):
    """Return the header stamp (ns) of a serialized sensor_msgs/Image."""
    return tokens.stamp_to_ns(deserialize_message(data, Image).header.stamp)


class Session:
    """A client on a fresh domain plus helpers to run CLI verbs there; a context manager."""

    def __init__(self):
        self.domain = next_domain_id()
        self.client = Client(self.domain)
        self.procs = []

    def __enter__(self):
        return self

    def __exit__(self, *_):
        self.close()

    def cli(self, *argv):
        """Start `riskmonitor VERB ...` (quiet) on the session's domain; return the process."""
        env = {**ros_env(self.domain), 'PYTHONFAULTHANDLER': '1'}
        proc = subprocess.Popen([sys.executable, '-m', 'riskmonitor_ros.cli.main', *argv,
                                 '--quiet'], env=env, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True, stdin=subprocess.DEVNULL)
        self.procs.append(proc)
        return proc

    def raw(self, topic, msg_type=Image, qos=None):
        """Collect (arrival time, serialized bytes) of every message on topic."""
        box = []
        self.client.node.create_subscription(
            msg_type, topic, lambda data, info: box.append((time.monotonic(), data)),
            qos or QoSProfile(depth=100), raw=True)
        return box

    def call(self, service, node='riskmonitor_replay'):
        """Call a std_srvs/Trigger service of a child's node; return the response."""
        client = self.client.node.create_client(Trigger, f'/{node}/{service}')
        assert client.wait_for_service(timeout_sec=20), service
        future = client.call_async(Trigger.Request())
        assert self.client.spin_until(future.done, 10), service
        return future.result()

    def finish(self, proc, timeout=60):
        """Spin until proc exits, draining its pipes meanwhile (a full pipe would block it)."""
        output = []

        def exited():
            try:
                output.append(proc.communicate(timeout=0.01))
            except subprocess.TimeoutExpired:
                return False
            return True

        if not self.client.spin_until(exited, timeout):
            proc.send_signal(signal.SIGABRT)  # faulthandler prints every thread's stack
            _, err = proc.communicate(timeout=10)
            raise AssertionError(f'no exit within {timeout} s; its stderr:\n{err[-6000:]}')
        out, err = output[-1]
        return proc.returncode, out, err

    def close(self):
        """Kill what still runs; close the client."""
        for proc in self.procs:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        self.client.close()
