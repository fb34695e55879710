"""`riskmonitor watch --foxglove`: the live node's topics served to the Foxglove app.

A WebSocket server of the Foxglove SDK (`foxglove-sdk`, the `viz` extra) on an rclpy node:
the monitor's `~/risk`, `~/brake`, `~/warning`, `~/status` and its `/diagnostics` status go out
as JSON channels of the same names, and the planner's scene (its plan and the perceived agents,
from `/planner/plan_waypoints`, `/planner/agent_boxes`, `/planner/agent_trajectories`,
`/planner/mode_scores` when the planner publishes them) as a Foxglove SceneUpdate channel
(`/riskmonitor/scene`, frame `ego`, scene.py), coloured by the brake. The layout
`config/foxglove_layout.json` arranges them: the scene in a 3D panel, the risk plotted against
the threshold, the brake and warning as indicators, the status as raw messages.

The SDK is not a ROS node: this is, and it relays each message with its log time (the frame's
stamp where the message has one). Nothing here touches the monitor's own path.
"""
import time

import numpy as np

from riskmonitor_ros import bag, scene, tokens

DEFAULT_PORT = 8765
SCENE_TOPIC = '/riskmonitor/scene'
GEOMETRY = {bag.PLAN_WAYPOINTS_TOPIC: 'plan_waypoints', bag.AGENT_BOXES_TOPIC: 'agent_boxes',
            bag.AGENT_TRAJECTORIES_TOPIC: 'agent_trajectories',
            bag.MODE_SCORES_TOPIC: 'mode_scores'}
PENDING_FRAMES = 20  # scene frames waiting for their other topics, the oldest dropped
_NUMBER = {'type': 'number'}
_BOOL = {'type': 'boolean'}
SCHEMAS = {
    'risk': {'type': 'object', 'properties': {'risk': _NUMBER}},
    'brake': {'type': 'object', 'properties': {'brake': _BOOL}},
    'warning': {'type': 'object', 'properties': {'warning': _BOOL}},
    'status': {'type': 'object', 'properties': {
        'level': {'type': 'integer'}, 'name': {'type': 'string'},
        'message': {'type': 'string'}, 'values': {'type': 'object'},
        'risk': _NUMBER, 'threshold': _NUMBER, 'brake': _BOOL}},
}


def _status_dict(msg):
    """Return a DiagnosticArray's first status as a JSON-able dict, numbers as numbers."""
    status = msg.status[0]
    values = {kv.key: kv.value for kv in status.values}
    out = {'level': int.from_bytes(status.level, 'little') if isinstance(status.level, bytes)
           else int(status.level), 'name': status.name, 'message': status.message,
           'values': values}
    for key in ('risk', 'threshold'):
        if key in values:
            out[key] = float(values[key])
    if 'brake' in values:
        out['brake'] = values['brake'] == 'true'
    return out


class FoxgloveBridge:
    """Relay the monitor's and the planner's topics from an rclpy node to a Foxglove server."""

    def __init__(self, node, target='/riskmonitor', host='127.0.0.1', port=DEFAULT_PORT,
                 planner_topics=None):
        import foxglove
        from foxglove.channels import SceneUpdateChannel
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import Image
        from std_msgs.msg import Bool, Float32

        self.node, self.target, self.host = node, target.rstrip('/'), host
        self.server = foxglove.start_server(name='riskmonitor', host=host, port=port)
        self.port = self.server.port
        t = self.target
        self.channels = {name: foxglove.Channel(f'{t}/{name}', schema=schema)
                         for name, schema in SCHEMAS.items()}
        self.channels['diagnostics'] = foxglove.Channel('/diagnostics', schema=SCHEMAS['status'])
        self.scene_channel = SceneUpdateChannel(SCENE_TOPIC)
        qos = QoSProfile(depth=50, reliability=ReliabilityPolicy.BEST_EFFORT)  # matches any
        self.brake, self.risk, self.relayed = False, None, 0
        self._pending = {}  # stamp -> {bag topic: array}
        node.create_subscription(Float32, f'{t}/risk', self._on_risk, qos)
        node.create_subscription(Bool, f'{t}/brake', self._on_bool('brake'), qos)
        node.create_subscription(Bool, f'{t}/warning', self._on_bool('warning'), qos)
        node.create_subscription(DiagnosticArray, f'{t}/status', self._on_status, qos)
        node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics, 10)
        topics = dict(planner_topics or {k: k for k in GEOMETRY})
        self._geometry_names = {t: node.resolve_topic_name(topics[t]) for t in GEOMETRY}
        self._publishing, self._seen, self._looked_up_s = set(), set(), -1e9
        for topic in GEOMETRY:
            node.create_subscription(Image, topics[topic],
                                     lambda m, k=topic: self._on_geometry(k, m), qos)

    def _log(self, name, payload, log_time_ns=None):
        self.channels[name].log(payload, log_time=log_time_ns or time.time_ns())
        self.relayed += 1

    def _on_risk(self, msg):
        self.risk = float(msg.data)
        self._log('risk', {'risk': self.risk})

    def _on_bool(self, name):
        def relay(msg):
            if name == 'brake':
                self.brake = bool(msg.data)
            self._log(name, {name: bool(msg.data)})
        return relay

    def _on_status(self, msg):
        self._log('status', _status_dict(msg), tokens.stamp_to_ns(msg.header.stamp) or None)

    def _on_diagnostics(self, msg):
        if msg.status and msg.status[0].name.startswith(self.target.lstrip('/')):
            self._log('diagnostics', _status_dict(msg))

    def _on_geometry(self, topic, msg):
        try:
            array = tokens.image_to_array(msg, topic)
        except tokens.TokenContractError as err:
            self.node.get_logger().warn(f'scene: {err}', throttle_duration_sec=5.0)
            return
        stamp = tokens.stamp_to_ns(msg.header.stamp)
        self._seen.add(topic)
        frame = self._pending.setdefault(stamp, {})
        frame[topic] = np.asarray(array)
        # Topics arrive in any order: a frame is drawn once every geometry topic that has a
        # publisher (looked up at most once a second) is in, the plan at least.
        if bag.PLAN_WAYPOINTS_TOPIC in frame and self._published() <= set(frame):
            del self._pending[stamp]
            drawn = scene.frame_scene(frame, self.risk, self.brake)
            self.scene_channel.log(scene.scene_update(drawn, stamp), log_time=stamp)
            self.relayed += 1
        while len(self._pending) > PENDING_FRAMES:
            self._pending.pop(min(self._pending))

    def _published(self):
        """Return the geometry topics a frame waits for: those with a publisher (looked up at
        most once a second) and those that ever arrived (discovery can lag the first frames)."""
        now = time.monotonic()
        if now - self._looked_up_s > 1.0:
            self._looked_up_s = now
            self._publishing = {t for t, name in self._geometry_names.items()
                                if self.node.count_publishers(name) > 0}
        return self._publishing | self._seen

    def close(self):
        self.server.stop()


def channel_topics(target='/riskmonitor'):
    """Return the topics the bridge serves (the layout's)."""
    return sorted([f'{target}/{name}' for name in SCHEMAS] + ['/diagnostics', SCENE_TOPIC])


def describe(bridge):
    """Return the line that says where the server is."""
    return (f'Foxglove WebSocket server on ws://{bridge.host}:{bridge.port} (in the Foxglove app: '
            'Open connection, Foxglove WebSocket; layout config/foxglove_layout.json): '
            + ', '.join(channel_topics(bridge.target)))
