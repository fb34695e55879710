"""U-opt's analogue: gradient steps on the plan against the planner's own predicted boxes."""
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from riskmonitor_bench.resources import PLANNER_PATH
from riskmonitor_bench.sim import labels, scenarios, uopt
from riskmonitor_bench.sim.episode import run_episode
from riskmonitor_bench.sim.planner import load_planner

STEPS = np.arange(1, 7)[:, None]  # horizon steps k = 1..6
PLAN = np.c_[5.0 * STEPS, 0.0 * STEPS].astype(np.float32)  # straight ahead at 10 m/s


def _frame(agents, plan=PLAN):
    """Return a FrameOutput-like frame of agents, each (box (5,), [(trajectory (6, 2), score)])."""
    boxes = np.array([box for box, _ in agents], np.float32).reshape(-1, 5)
    n_modes = len(agents[0][1]) if agents else 2
    trajectories = np.array([[t for t, _ in modes] for _, modes in agents],
                            np.float32).reshape(len(agents), n_modes, 6, 2)
    scores = np.array([[p for _, p in modes] for _, modes in agents],
                      np.float32).reshape(len(agents), n_modes)
    return SimpleNamespace(plan_waypoints=plan, trajectories=trajectories, mode_scores=scores,
                           agent_boxes=boxes)


def _stopped(x, y, scores=(0.5, 0.5)):
    """Return a stopped car at (x, y) whose every mode stays there."""
    box = np.array([x, y, 5.0, 2.0, 0.0])
    return box, [(np.tile(box[:2], (6, 1)), p) for p in scores]


def _loss_against_stopped(plan, x, y):
    boxes = torch.tensor([x, y, 5.0, 2.0, 0.0], dtype=torch.float64).expand(1, 1, 6, 5)
    plan = torch.as_tensor(plan, dtype=torch.float64)[None]
    return float(labels.collision_loss(plan, boxes, torch.ones(1, 1, 6, dtype=torch.bool))[0])


def test_uopt_lowers_its_own_collision_loss_on_a_plan_into_a_predicted_box():
    # A car stopped 22 m ahead, half a metre left of the plan: steps 4 and 5 overlap it.
    frame = _frame([_stopped(22.0, 0.5), _stopped(-40.0, 20.0)])
    before = _loss_against_stopped(PLAN, 22.0, 0.5)
    waypoints, info = uopt.optimize_plan(frame)
    assert before > 2.0 and info['initial_loss'] == pytest.approx(before)
    after = _loss_against_stopped(waypoints, 22.0, 0.5)
    assert after == pytest.approx(info['final_loss']) and after < 0.05 * before
    assert 0 < info['steps'] <= uopt.UoptSettings().steps
    moved = np.linalg.norm(waypoints - PLAN, axis=1)
    assert moved[:2].max() < 0.01  # the steps before the car stay where they were
    assert info['shift_m'] == pytest.approx(moved.max(), abs=1e-5)
    assert 0.5 < info['shift_m'] < 5.0  # about what 10 steps of 0.5 m per unit gradient reach


def test_a_collision_free_plan_comes_back_unchanged():
    for agents in ([_stopped(22.0, 8.0)], [_stopped(-30.0, 0.0), _stopped(60.0, 0.0)], []):
        waypoints, info = uopt.optimize_plan(_frame(agents))
        assert np.array_equal(waypoints, PLAN) and waypoints.dtype == np.float32
        assert info == {'initial_loss': 0.0, 'final_loss': 0.0, 'steps': 0, 'shift_m': 0.0}


def test_weighted_modes_count_every_mode_by_its_score_and_top_only_the_best():
    # The likely mode (0.9) stays 8 m aside; the unlikely one (0.1) cuts into the plan.
    box = np.array([20.0, 8.0, 5.0, 2.0, 0.0])
    cut_in = np.c_[np.full(6, 20.0), np.linspace(6.0, 0.5, 6)]
    frame = _frame([(box, [(np.tile(box[:2], (6, 1)), 0.9), (cut_in, 0.1)])])
    top, info = uopt.optimize_plan(frame, uopt.UoptSettings(modes='top'))
    assert np.array_equal(top, PLAN) and info['initial_loss'] == 0.0
    weighted, info = uopt.optimize_plan(frame)
    assert info['initial_loss'] > 0 and info['final_loss'] < info['initial_loss']
    assert not np.array_equal(weighted, PLAN)


def test_the_result_never_scores_worse_than_the_plan_and_is_deterministic():
    rng = np.random.default_rng(0)
    settings = uopt.UoptSettings()
    for _ in range(10):
        agents = [_stopped(*xy, scores=rng.dirichlet(np.ones(3)))
                  for xy in rng.uniform([0.0, -4.0], [35.0, 4.0], (4, 2))]
        frame = _frame(agents)
        waypoints, info = uopt.optimize_plan(frame)
        again, _ = uopt.optimize_plan(frame)
        assert np.array_equal(waypoints, again)
        boxes, weights = uopt.predicted_boxes(frame)
        reference = torch.as_tensor(PLAN, dtype=torch.float64)[None]
        start, _ = uopt.objective(reference, reference, boxes, weights, settings)
        end, collision = uopt.objective(torch.as_tensor(waypoints, dtype=torch.float64)[None],
                                        reference, boxes, weights, settings)
        assert float(end) <= float(start) + 1e-6
        assert float(collision) == pytest.approx(info['final_loss'], abs=1e-5)


def test_predicted_boxes_follow_the_trajectories_with_the_mode_scores():
    box = np.array([10.0, 3.0, 4.0, 2.0, 0.3])
    forward = box[:2] + np.c_[STEPS[:, 0] * 2.0, np.zeros(6)]
    frame = _frame([(box, [(forward, 0.7), (np.tile(box[:2], (6, 1)), 0.3)])])
    boxes, weights = uopt.predicted_boxes(frame)
    assert boxes.shape == (2, 6, 5) and weights.tolist() == pytest.approx([0.7, 0.3])
    np.testing.assert_allclose(boxes[0, :, :2].numpy(), forward)
    assert boxes[0, :, 4].abs().max() < 1e-9  # heading of travel along +x
    assert boxes[1, :, 4].tolist() == pytest.approx([0.3] * 6)  # stopped: perceived heading
    top, weights = uopt.predicted_boxes(frame, 'top')
    assert top.shape == (1, 6, 5) and weights.tolist() == [1.0]
    np.testing.assert_allclose(top[0].numpy(), boxes[0].numpy())


def test_settings_are_checked():
    for bad in ({'steps': -1}, {'steps': 2.5}, {'step_m': 0.0}, {'prior_weight': -1.0},
                {'modes': 'best'}, {'safety_m': -0.5}):
        with pytest.raises(ValueError):
            uopt.UoptSettings(**bad)
    assert uopt.UoptSettings().to_dict()['modes'] == 'weighted'


def test_run_episode_tracks_the_optimised_plan_and_keeps_the_planner_tokens():
    model = load_planner(PLANNER_PATH)[0]
    scene = next(s for s in scenarios.select('test', ('stationary',)) if s.actor == 'obstacle')
    planner = run_episode(scene, 1, model)

    def stop(out):  # an optimiser that always plans to stand still
        return np.zeros_like(out.plan_waypoints)

    stopped = run_episode(scene, 1, model, plan_optimizer=stop)
    first, base = stopped.outputs[0], planner.outputs[0]
    assert np.array_equal(first.plan_token, base.plan_token)  # the same frame, the same tokens
    assert np.array_equal(first.motion_tokens, base.motion_tokens)
    assert np.array_equal(first.planner_waypoints, base.plan_waypoints)
    assert base.planner_waypoints is None
    assert all(not o.plan_waypoints.any() for o in stopped.outputs)
    # The controller tracks the optimised plan: the ego stops short of the obstacle.
    assert not stopped.collided and stopped.ego_poses[-1][3] < 0.5
    assert stopped.collision_loss.shape == (len(stopped.outputs),)

    optimizer = uopt.PlanOptimizer()
    run = run_episode(scene, 1, model, plan_optimizer=optimizer)
    assert len(optimizer.infos) == len(optimizer.seconds) == len(run.outputs)
    changed = [i for i, info in enumerate(optimizer.infos) if info['steps']]
    assert changed  # the planner drives at the obstacle: U-opt moves some of its plans
    for i, out in enumerate(run.outputs):
        assert np.array_equal(out.plan_waypoints, out.planner_waypoints) == (i not in changed)
