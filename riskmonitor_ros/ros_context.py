"""rclpy start-up and shutdown for the command-line tools.

The tools install their own SIGINT / SIGTERM handling (a recording must be closed and indexed,
a replay must stop between messages), so rclpy's signal handlers stay off; shutdown always runs.
"""
from contextlib import contextmanager
import os
import random

# Domain ids the tools pick at random when neither --domain-id nor ROS_DOMAIN_ID says; the tests
# take theirs from TEST_DOMAINS, so a test run and a demo beside it never share a domain.
TOOL_DOMAINS = range(100, 150)
TEST_DOMAINS = range(10, 100)


@contextmanager
def ros_session(domain_id=None):
    """Initialise rclpy (on `domain_id`, else $ROS_DOMAIN_ID) for a with block, then shut down."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    kwargs = {} if domain_id is None else {'domain_id': int(domain_id)}
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO, **kwargs)
    try:
        yield
    finally:
        rclpy.try_shutdown()


def pick_domain(domain_id=None):
    """Return `domain_id`, else $ROS_DOMAIN_ID, else a random id of TOOL_DOMAINS."""
    if domain_id is not None:
        return int(domain_id)
    if os.environ.get('ROS_DOMAIN_ID'):
        return int(os.environ['ROS_DOMAIN_ID'])
    return random.choice(TOOL_DOMAINS)
