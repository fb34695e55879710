"""The planner's scene of one frame, for viewers: the ego's plan and the perceived agents.

ROS-free. `frame_scene` turns the planner's explicit outputs (the bag layout of
planner_tap.explicit_outputs) and the monitor's verdict into neutral primitives in the ego frame
(x forward, y left, metres): the ego's box and its plan as a line, coloured by the brake, each
agent's box and its most likely forecast. Two encodings of the same primitives:
`marker_array` (visualization_msgs/MarkerArray as a dict, for rosbag2 bags: `score --bag-out
--scene`) and `scene_update` (Foxglove's SceneUpdate, for the live server of `watch
--foxglove`). Both open in Foxglove's 3D panel.
"""
from dataclasses import dataclass, field
import math

import numpy as np

from riskmonitor_ros import bag

FRAME_ID = 'ego'  # the planner's ego frame at the frame's stamp
EGO_BOX = (4.5, 1.9)  # length, width (m) drawn for the ego
BOX_HEIGHT_M = 1.5
COLORS = {  # r, g, b, a
    'plan': (0.2, 0.6, 1.0, 1.0),
    'plan_brake': (1.0, 0.15, 0.1, 1.0),
    'ego': (0.2, 0.6, 1.0, 0.8),
    'agent': (1.0, 0.75, 0.1, 0.7),
    'forecast': (1.0, 0.75, 0.1, 0.9),
}


@dataclass
class Box:
    x: float
    y: float
    length: float
    width: float
    heading: float
    color: tuple


@dataclass
class Line:
    points: np.ndarray  # (P, 2)
    color: tuple
    width: float = 0.3


@dataclass
class Scene:
    """One frame's primitives in the ego frame."""

    boxes: list = field(default_factory=list)
    lines: list = field(default_factory=list)
    text: str = ''


def frame_scene(tensors, risk=None, brake=False):
    """Return the Scene of one frame from {topic: array} of the planner's explicit outputs.

    Topics absent are left out (a frame without boxes draws the plan alone). risk and brake:
    the monitor's, shown as the plan's colour and a caption.
    """
    scene = Scene()
    scene.boxes.append(Box(0.0, 0.0, *EGO_BOX, 0.0, COLORS['ego']))
    plan = tensors.get(bag.PLAN_WAYPOINTS_TOPIC)
    if plan is not None and len(plan):
        points = np.vstack([np.zeros((1, 2), np.float32), np.asarray(plan, np.float32)])
        scene.lines.append(Line(points, COLORS['plan_brake' if brake else 'plan'], 0.5))
    boxes = tensors.get(bag.AGENT_BOXES_TOPIC)
    n_agents = 0 if boxes is None else len(boxes)
    for row in (boxes if boxes is not None else ()):
        x, y, length, width, heading = (float(v) for v in row)
        scene.boxes.append(Box(x, y, length, width, heading, COLORS['agent']))
    trajectories = tensors.get(bag.AGENT_TRAJECTORIES_TOPIC)
    scores = tensors.get(bag.MODE_SCORES_TOPIC)
    if trajectories is not None and n_agents and len(trajectories):
        modes = len(trajectories) // n_agents
        paths = np.asarray(trajectories, np.float32).reshape(n_agents, modes, -1, 2)
        best = (np.argmax(np.asarray(scores).reshape(n_agents, modes), axis=1)
                if scores is not None else np.zeros(n_agents, int))
        for a in range(n_agents):
            scene.lines.append(Line(paths[a, best[a]], COLORS['forecast'], 0.2))
    if risk is not None:
        scene.text = f'risk {risk:.3f}' + ('  BRAKE' if brake else '')
    return scene


def _quaternion_z(heading):
    return {'x': 0.0, 'y': 0.0, 'z': math.sin(heading / 2), 'w': math.cos(heading / 2)}


def _rgba(color):
    return dict(zip('rgba', (float(c) for c in color)))


def marker_array(scene, stamp_ns):
    """Return a visualization_msgs/msg/MarkerArray dict of the scene (bag.BagWriter's)."""
    from riskmonitor_ros.tokens import ns_to_stamp

    sec, nanosec = ns_to_stamp(stamp_ns)
    header = {'stamp': {'sec': sec, 'nanosec': nanosec}, 'frame_id': FRAME_ID}
    markers = [_marker(header, 0, 3)]  # DELETEALL: the last frame's agents go
    for i, b in enumerate(scene.boxes):
        markers.append(_marker(header, i + 1, 0, 1, {
            'position': {'x': b.x, 'y': b.y, 'z': BOX_HEIGHT_M / 2},
            'orientation': _quaternion_z(b.heading)},
            {'x': b.length, 'y': b.width, 'z': BOX_HEIGHT_M}, b.color, ns='boxes'))
    for i, line in enumerate(scene.lines):
        m = _marker(header, i + 1, 0, 4, None, {'x': line.width, 'y': 0.0, 'z': 0.0},
                    line.color, ns='lines')
        m['points'] = [{'x': float(x), 'y': float(y), 'z': 0.1} for x, y in line.points]
        markers.append(m)
    if scene.text:
        m = _marker(header, 1, 0, 9, {'position': {'x': 0.0, 'y': 0.0, 'z': 3.0},
                                      'orientation': _quaternion_z(0.0)},
                    {'x': 0.0, 'y': 0.0, 'z': 1.0}, (1.0, 1.0, 1.0, 1.0), ns='text')
        m['text'] = scene.text
        markers.append(m)
    return {'markers': markers}


def _marker(header, marker_id, action, marker_type=0, pose=None, scale=None, color=None,
            ns='scene'):
    """Return one visualization_msgs/msg/Marker dict, every field set."""
    return {
        'header': header, 'ns': ns, 'id': marker_id, 'type': marker_type, 'action': action,
        'pose': pose or {'position': {'x': 0.0, 'y': 0.0, 'z': 0.0},
                         'orientation': _quaternion_z(0.0)},
        'scale': scale or {'x': 1.0, 'y': 1.0, 'z': 1.0},
        'color': _rgba(color or (0.0, 0.0, 0.0, 0.0)),
        'lifetime': {'sec': 0, 'nanosec': 0}, 'frame_locked': False, 'points': [],
        'colors': [], 'texture_resource': '',
        'texture': {'header': {'stamp': {'sec': 0, 'nanosec': 0}, 'frame_id': ''},
                    'format': '', 'data': b''},
        'uv_coordinates': [], 'text': '', 'mesh_resource': '',
        'mesh_file': {'filename': '', 'data': b''}, 'mesh_use_embedded_materials': False}


def scene_update(scene, stamp_ns):
    """Return the scene as a foxglove.messages.SceneUpdate (the foxglove-sdk package)."""
    from foxglove import messages as fm

    stamp = fm.Timestamp(sec=stamp_ns // 10**9, nsec=stamp_ns % 10**9)

    def pose(x=0.0, y=0.0, z=0.0, heading=0.0):
        return fm.Pose(position=fm.Vector3(x=x, y=y, z=z),
                       orientation=fm.Quaternion(**_quaternion_z(heading)))

    def color(c):
        return fm.Color(r=c[0], g=c[1], b=c[2], a=c[3])
    cubes = [fm.CubePrimitive(pose=pose(b.x, b.y, BOX_HEIGHT_M / 2, b.heading),
                              size=fm.Vector3(x=b.length, y=b.width, z=BOX_HEIGHT_M),
                              color=color(b.color)) for b in scene.boxes]
    lines = [fm.LinePrimitive(type=fm.LinePrimitiveLineType.LineStrip, pose=pose(),
                              thickness=line.width, scale_invariant=False,
                              points=[fm.Point3(x=float(x), y=float(y), z=0.1)
                                      for x, y in line.points],
                              color=color(line.color)) for line in scene.lines]
    texts = [fm.TextPrimitive(pose=pose(z=3.0), billboard=True, font_size=14.0,
                              scale_invariant=True, color=color((1.0, 1.0, 1.0, 1.0)),
                              text=scene.text)] if scene.text else []
    entity = fm.SceneEntity(timestamp=stamp, frame_id=FRAME_ID, id='planner', cubes=cubes,
                            lines=lines, texts=texts)
    return fm.SceneUpdate(entities=[entity])
