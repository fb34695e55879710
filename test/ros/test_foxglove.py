"""`riskmonitor watch --foxglove` over real rclpy: a Foxglove WebSocket client subscribes to the
server's channels and decodes the monitor's messages and the planner's scene."""
import base64
import json
from pathlib import Path
import socket
import struct
import subprocess
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
import numpy as np
import pytest
from ros_harness import Client, next_domain_id, ros_env
from std_msgs.msg import Bool, Float32

from riskmonitor_ros import bag, tokens
from riskmonitor_ros.foxglove_bridge import channel_topics, SCENE_TOPIC
from riskmonitor_ros.planner_tap import explicit_outputs, RosTokenPublisher

websockets = pytest.importorskip('websockets.sync.client')
REPO = Path(__file__).resolve().parents[2]
STAMP = 1_700_000_123_400_000_000


def _free_port():
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def _decoder(channel):
    """Return bytes -> message of an advertised channel: JSON, or protobuf from its schema."""
    if channel['encoding'] == 'json':
        return lambda data: json.loads(data)
    files = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(channel['schema']))
    pool = descriptor_pool.DescriptorPool()
    for f in files.file:
        pool.Add(f)
    cls = message_factory.GetMessageClass(pool.FindMessageTypeByName(channel['schemaName']))
    return cls.FromString


def test_the_server_advertises_the_topics_and_relays_messages_and_the_scene(tmp_path):
    domain, port = next_domain_id(), _free_port()
    server = subprocess.Popen(
        [sys.executable, '-m', 'riskmonitor_ros.cli.main', 'watch', '--foxglove', str(port),
         '--duration', '60'], env=ros_env(domain), stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT, text=True)
    client = Client(domain)
    try:
        node = client.node
        risk = node.create_publisher(Float32, '/riskmonitor/risk', 10)
        brake = node.create_publisher(Bool, '/riskmonitor/brake', 10)
        status = node.create_publisher(DiagnosticArray, '/riskmonitor/status', 10)
        planner = RosTokenPublisher(node)
        boxes = np.array([[12.0, 1.5, 4.5, 1.9, 0.1], [25.0, -3.0, 4.0, 1.8, 0.0]], np.float32)
        geometry = explicit_outputs(
            plan_waypoints=np.cumsum(np.full((6, 2), [2.0, 0.0], np.float32), 0),
            trajectories=np.zeros((2, 3, 6, 2), np.float32) + boxes[:, None, None, :2],
            mode_scores=np.array([[0.2, 0.7, 0.1], [0.5, 0.3, 0.2]], np.float32),
            agent_boxes=boxes)
        line = server.stdout.readline()
        assert 'Foxglove WebSocket server' in line, line + server.stdout.read()
        with websockets.connect(f'ws://127.0.0.1:{port}', subprotocols=['foxglove.sdk.v1'],
                                open_timeout=10) as ws:
            channels = {}
            while set(channels) != set(channel_topics()):
                message = json.loads(ws.recv(timeout=10))
                if message['op'] == 'advertise':
                    channels.update({c['topic']: c for c in message['channels']})
            by_id = {c['id']: c for c in channels.values()}
            ws.send(json.dumps({'op': 'subscribe', 'subscriptions': [
                {'id': c['id'], 'channelId': c['id']} for c in channels.values()]}))
            decode = {c['id']: _decoder(c) for c in channels.values()}
            got = {}
            deadline = time.monotonic() + 30

            def complete():  # every channel, and a scene drawn with the agents in it
                return len(got) >= 4 and SCENE_TOPIC in got and len(
                    got[SCENE_TOPIC][1].entities[0].cubes) == 3
            while not complete() and time.monotonic() < deadline:
                risk.publish(Float32(data=0.625))
                brake.publish(Bool(data=True))
                frame = DiagnosticArray()
                frame.header.stamp.sec, frame.header.stamp.nanosec = tokens.ns_to_stamp(STAMP)
                frame.status = [DiagnosticStatus(
                    level=DiagnosticStatus.WARN, name='riskmonitor: frame', message='brake',
                    values=[KeyValue(key='risk', value='0.625'),
                            KeyValue(key='brake', value='true')])]
                status.publish(frame)
                planner(STAMP, geometry)
                client.spin_for(0.2)
                try:
                    while True:
                        data = ws.recv(timeout=0.05)
                        if isinstance(data, bytes) and data[0] == 1:  # message data
                            sub, log_time = struct.unpack_from('<IQ', data, 1)
                            topic = by_id[sub]['topic']
                            got[topic] = (log_time, decode[sub](data[13:]))
                except TimeoutError:
                    pass
        assert {'/riskmonitor/risk', '/riskmonitor/brake', '/riskmonitor/status',
                SCENE_TOPIC} <= set(got), sorted(got)
        assert got['/riskmonitor/risk'][1] == {'risk': 0.625}
        assert got['/riskmonitor/brake'][1] == {'brake': True}
        log_time, frame_status = got['/riskmonitor/status']
        assert log_time == STAMP and frame_status['risk'] == 0.625 and frame_status['brake']
        assert channels[SCENE_TOPIC]['schemaName'] == 'foxglove.SceneUpdate'
        log_time, update = got[SCENE_TOPIC]
        (entity,) = update.entities
        assert log_time == STAMP and entity.frame_id == 'ego'
        assert entity.timestamp.seconds * 10**9 + entity.timestamp.nanos == STAMP
        cubes = [(c.pose.position.x, c.pose.position.y, c.size.x) for c in entity.cubes]
        np.testing.assert_allclose(cubes[1:], [(12.0, 1.5, 4.5), (25.0, -3.0, 4.0)], rtol=1e-6)
        plan, *forecasts = entity.lines
        assert (plan.points[-1].x, plan.points[-1].y) == pytest.approx((12.0, 0.0))
        assert plan.color.r == 1.0  # drawn red: the brake is on
        assert len(forecasts) == 2
    finally:
        client.close()
        server.terminate()
        server.wait(timeout=20)


def test_the_shipped_layout_shows_the_served_topics():
    layout = json.loads((REPO / 'config' / 'foxglove_layout.json').read_text())
    text = json.dumps(layout['configById'])
    for topic in ('/riskmonitor/risk', '/riskmonitor/brake', '/riskmonitor/status',
                  SCENE_TOPIC):
        assert topic in text, topic
    assert bag.PLAN_WAYPOINTS_TOPIC not in text  # the scene, not the raw tensors
