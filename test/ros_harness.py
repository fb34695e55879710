"""Multi-process ROS test harness: the node in its own process, a client here, one domain each.

Every test gets its own ROS_DOMAIN_ID and discovery stays on localhost, so parallel runs cannot
cross-talk. Real rclpy and Fast DDS on loopback; nothing is mocked.
"""
import itertools
import os
from pathlib import Path
import time

import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
import torch

from riskmonitor_ros import tokens
from riskmonitor_ros.checkpoint import save_checkpoint
from riskmonitor_ros.model import build_model, ModelConfig
from riskmonitor_ros.node_process import NodeProcess, ros_env  # noqa: F401 (ros_env for tests)
from riskmonitor_ros.ros_context import TEST_DOMAINS

D, N_MODES = 16, 3
T0_NS = 1_700_000_000_000_000_000
PLAN_TOPIC, MOTION_TOPIC = '/planner/plan_token', '/planner/motion_tokens'
# pytest-xdist runs the tests in worker processes gw0, gw1, ...; each takes its own share of
# TEST_DOMAINS so that two tests running at once never meet, nor a tool (TOOL_DOMAINS).
_WORKER = int(os.environ.get('PYTEST_XDIST_WORKER', 'gw0')[2:])
_WORKERS = int(os.environ.get('PYTEST_XDIST_WORKER_COUNT', '1'))
_domains = itertools.count((os.getpid() * 13) % 80)


def next_domain_id():
    """Return a ROS domain id for one test, distinct within this pytest run."""
    share = len(TEST_DOMAINS) // _WORKERS
    return TEST_DOMAINS[_WORKER * share + next(_domains) % share]


def stamp(i):
    """Return the stamp of frame i: 10 Hz from T0."""
    return T0_NS + i * 100_000_000


def controlled_checkpoint(path):
    """Write an LP-FCN checkpoint whose risk is sigmoid(10 * relu(plan[0]) - 5).

    Plan token [1, 0, ...] gives risk 0.993, an all-zero plan token 0.0067: tests choose the
    risk of each frame.
    """
    cfg = ModelConfig(model='lpfcn', d=D, n_modes=N_MODES, n_members=2, n_heads=4,
                      hidden_dim=4)
    model = build_model(cfg)
    with torch.no_grad():
        for p in model.parameters():
            p.zero_()
        model.fc1.weight[:, 0, 0] = 1.0
        model.fc2.weight[:, 0, 0] = 10.0
        model.fc2.bias[:] = -5.0
    save_checkpoint(path, model, 0.5, {'purpose': 'test'})
    return path


def riskmonitor_checkpoint(path, seed=0):
    """Write a randomly initialised RiskMonitor checkpoint of the test size."""
    torch.manual_seed(seed)
    cfg = ModelConfig(d=D, n_modes=N_MODES, n_members=3, n_heads=4, ffn_dim=32, hidden_dim=16)
    save_checkpoint(path, build_model(cfg), 0.5, {'purpose': 'test'})
    return path


def plan_token(risky):
    """Return a plan token that the controlled checkpoint scores high (risky) or low."""
    plan = np.zeros((1, D), np.float32)
    plan[0, 0] = 1.0 if risky else 0.0
    return plan


def motion_tokens(n_agents, seed=0):
    """Return (N_a, N_m, d) random motion tokens."""
    return np.random.default_rng(seed).normal(size=(n_agents, N_MODES, D)).astype(np.float32)


def start_node(domain_id, checkpoint, log_dir, extra_args=(), **params):
    """Start riskmonitor_node in a child process on the planner topics with these parameters."""
    return NodeProcess(domain_id, params={'checkpoint': str(checkpoint), **params},
                       remaps={'plan_token': PLAN_TOPIC, 'motion_tokens': MOTION_TOPIC},
                       log_path=Path(log_dir) / f'node_{domain_id}.log', extra_args=extra_args)


class Client:
    """A test-side rclpy node on its own context and domain, with message recorders."""

    def __init__(self, domain_id, name='test_client'):
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = Node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.received = {}

    def record(self, msg_type, topic, qos=10):
        """Collect every message on topic; return the list it fills (with arrival times)."""
        box = self.received.setdefault(topic, [])
        self.node.create_subscription(msg_type, topic,
                                      lambda m: box.append((time.monotonic(), m)), qos)
        return box

    def spin_until(self, predicate, timeout_s):
        """Spin until predicate() is true; return whether it became true in time."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if predicate():
                return True
            self.executor.spin_once(timeout_sec=0.02)
        return predicate()

    def spin_for(self, seconds):
        """Spin for a fixed time."""
        self.spin_until(lambda: False, seconds)

    def close(self):
        """Destroy the node and shut the context down."""
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def publish_frame(plan_pub, motion_pub, stamp_ns, plan, motion):
    """Publish one frame's two halves."""
    plan_pub.publish(tokens.array_to_image(plan, stamp_ns))
    motion_pub.publish(tokens.array_to_image(motion, stamp_ns))


def diagnostic_values(msg):
    """Return the key/values of the first status of a DiagnosticArray as a dict."""
    return {kv.key: kv.value for kv in msg.status[0].values}
