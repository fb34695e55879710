"""The planner's scene for viewers: primitives from the bag layout, in both encodings."""
import numpy as np
import pytest

from riskmonitor_ros import bag, scene
from riskmonitor_ros.planner_tap import explicit_outputs


def _frame():
    boxes = np.array([[10.0, 2.0, 4.0, 2.0, np.pi / 2]], np.float32)
    paths = np.zeros((1, 3, 4, 2), np.float32)
    paths[0, 1] = [[11, 2], [12, 2], [13, 2], [14, 2]]  # mode 1, the likeliest
    return explicit_outputs(np.array([[1, 0], [2, 0], [3, 0], [4, 0]], np.float32), paths,
                            np.array([[0.1, 0.8, 0.1]], np.float32), boxes)


def test_the_scene_has_the_ego_its_plan_and_each_agents_likeliest_forecast():
    s = scene.frame_scene(_frame(), risk=0.8, brake=True)
    ego, agent = s.boxes
    assert (ego.x, ego.y, ego.length) == (0.0, 0.0, scene.EGO_BOX[0])
    assert (agent.x, agent.y, agent.heading) == pytest.approx((10.0, 2.0, np.pi / 2))
    plan, forecast = s.lines
    np.testing.assert_array_equal(plan.points, [[0, 0], [1, 0], [2, 0], [3, 0], [4, 0]])
    assert plan.color == scene.COLORS['plan_brake'] and s.text == 'risk 0.800  BRAKE'
    np.testing.assert_array_equal(forecast.points, [[11, 2], [12, 2], [13, 2], [14, 2]])
    calm = scene.frame_scene({bag.PLAN_WAYPOINTS_TOPIC: _frame()[bag.PLAN_WAYPOINTS_TOPIC]})
    assert len(calm.boxes) == 1 and calm.lines[0].color == scene.COLORS['plan'] and not calm.text


def test_marker_array_and_scene_update_encode_the_same_primitives():
    s = scene.frame_scene(_frame(), risk=0.8, brake=True)
    markers = scene.marker_array(s, 1_700_000_000_500_000_000)['markers']
    assert markers[0]['action'] == 3  # DELETEALL first: the last frame's agents go
    cubes = [m for m in markers if m['type'] == 1]
    strips = [m for m in markers if m['type'] == 4]
    assert len(cubes) == 2 and len(strips) == 2
    q = cubes[1]['pose']['orientation']
    assert (q['z'], q['w']) == pytest.approx((np.sqrt(0.5), np.sqrt(0.5)))  # heading pi / 2
    assert markers[0]['header']['stamp'] == {'sec': 1_700_000_000, 'nanosec': 500_000_000}
    pytest.importorskip('foxglove')
    # The SDK's message classes are write-only: their encoding is decoded in
    # test/ros/test_foxglove.py; here it must at least encode, larger with more primitives.
    full = scene.scene_update(s, 1_700_000_000_500_000_000).encode()
    bare = scene.scene_update(scene.Scene(), 1_700_000_000_500_000_000).encode()
    assert len(full) > len(bare) > 0
