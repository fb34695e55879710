"""The UniAD-style collision loss against hand-built cases."""
import numpy as np
import pytest
import torch

from riskmonitor_bench.sim import labels
from riskmonitor_bench.sim.perception import to_ego_frame
from riskmonitor_bench.sim.world import AgentStates

T = 6


def _straight_plan(speed=10.0):
    return torch.tensor([[[speed * 0.5 * (k + 1), 0.0] for k in range(T)]], dtype=torch.float64)


def _agent_track(x0, y, vx=0.0, length=5.0, width=2.0, heading=0.0):
    boxes = torch.tensor([[[x0 + vx * 0.5 * (k + 1), y, length, width, heading]
                           for k in range(T)]], dtype=torch.float64)
    return boxes[None], torch.ones(1, 1, T, dtype=torch.bool)


def test_a_stopped_car_in_the_plan_is_a_clear_collision():
    boxes, valid = _agent_track(15.0, 0.0)
    loss = labels.collision_loss(_straight_plan(), boxes, valid)
    assert loss.item() > 1.0


def test_near_miss_just_outside_the_safety_distance_is_zero():
    # Ego half width 1 m plus 1 m safety; agent half width 1 m: centres 3.05 m apart leave 1.05 m.
    boxes, valid = _agent_track(0.0, 3.05, vx=10.0)
    assert labels.collision_loss(_straight_plan(), boxes, valid).item() == 0.0
    boxes, valid = _agent_track(0.0, 2.95, vx=10.0)  # 0.95 m: inside the safety distance
    assert labels.collision_loss(_straight_plan(), boxes, valid).item() == pytest.approx(
        T * 0.05)
    boxes, valid = _agent_track(0.0, 3.05, vx=10.0)
    assert labels.collision_loss(_straight_plan(), boxes, valid, safety_m=0.0).item() == 0.0


def test_a_following_rear_agent_is_zero():
    boxes, valid = _agent_track(-12.0, 0.0, vx=10.0)
    assert labels.collision_loss(_straight_plan(), boxes, valid).item() == 0.0


def test_invalid_steps_do_not_count_and_the_loss_is_differentiable():
    boxes, valid = _agent_track(15.0, 0.0)
    valid[:] = False
    assert labels.collision_loss(_straight_plan(), boxes, valid).item() == 0.0
    plan = _straight_plan().requires_grad_(True)
    boxes, valid = _agent_track(15.0, 0.5)
    labels.collision_loss(plan, boxes, valid).backward()
    assert plan.grad.abs().sum() > 0


def test_plan_headings_follow_the_waypoints_and_hold_when_stopped():
    plan = torch.tensor([[[1.0, 1.0], [1.0, 2.0], [1.05, 2.0]]])
    heading = labels.plan_headings(plan)[0]
    assert heading.tolist() == pytest.approx([np.pi / 4, np.pi / 2, np.pi / 2])


def test_rotated_boxes_use_all_four_axes():
    half = torch.tensor([2.5, 1.0])
    origin, zero = torch.zeros(2), torch.tensor(0.0)
    # Overlapping along both of A's axes, but separated along B's (rotated -45 degrees).
    b_xy, b_heading = torch.tensor([2.2, 3.0]), torch.tensor(-np.pi / 4)
    assert labels.box_penetration(origin, zero, half, b_xy, b_heading, half).item() == 0.0
    assert labels.box_penetration(origin, zero, half, torch.tensor([2.2, 2.0]), b_heading,
                                  half).item() > 0.0


def test_label_run_uses_the_true_future_and_what_exists_at_the_run_end():
    # Ego plans straight at 10 m/s; a stopped car stands 12 m ahead. Three frames recorded.
    car = AgentStates(np.array([7]), np.array([[12.0, 0.0]]), np.zeros(1), np.zeros(1),
                      np.array([[5.0, 2.0]]))
    empty = AgentStates(np.zeros(0, np.int64), np.zeros((0, 2)), np.zeros(0), np.zeros(0),
                        np.zeros((0, 2)))
    plans = np.tile(_straight_plan().numpy(), (3, 1, 1))
    poses = [(0.0, 0.0, 0.0), (5.0, 0.0, 0.0), (10.0, 0.0, 0.0)]
    losses = labels.label_run(plans, [car, car, car, car], poses, to_ego_frame)
    assert (losses > 0).all()
    losses = labels.label_run(plans, [car, empty, empty, empty], poses, to_ego_frame)
    assert losses.tolist() == [0.0, 0.0, 0.0]  # the car vanished: no true future collision


def test_per_step_losses_sum_to_the_frame_loss_and_locate_the_first_overlap():
    # A plan straight ahead at 5 m a step; one car parked 22 m ahead in the ego lane. The ego
    # box (5 x 2 m, +1 m safety each side: half sizes 3.5 x 2) reaches the car's (2.5 x 1)
    # when the waypoint is within 6 m of x = 22. Step 4 (x = 20) overlaps 4 m along x and 3 m
    # across, step 5 (x = 25) 3 m along and 3 m across: the penetration is the smaller, 3 and
    # 3. Steps 1-3 and 6 (x = 30, 8 m away) do not overlap.
    plan = torch.tensor([[[5.0 * (t + 1), 0.0] for t in range(6)]], dtype=torch.float64)
    boxes = torch.zeros(1, 1, 6, 5, dtype=torch.float64)
    boxes[..., 0], boxes[..., 2], boxes[..., 3] = 22.0, 5.0, 2.0
    valid = torch.ones(1, 1, 6, dtype=torch.bool)
    steps = labels.collision_loss_steps(plan, boxes, valid)
    assert steps[0].tolist() == pytest.approx([0.0, 0.0, 0.0, 3.0, 3.0, 0.0])
    assert float(labels.collision_loss(plan, boxes, valid)[0]) == pytest.approx(6.0)
    # The cumulative horizon labels: nothing within 1.5 s (3 steps), a collision within 2 s.
    cumulative = steps.cumsum(-1)[0]
    assert cumulative[2] == 0.0 and cumulative[3] > 0.0
