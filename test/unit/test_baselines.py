"""Prediction-driven baselines (RBD, GMM, MC Dropout) and the planner frames they read."""
import json
from pathlib import Path

import numpy as np
import pytest
import torch

from riskmonitor_ros import bag, dataset, geometry
from riskmonitor_bench.evaluation import baselines
from riskmonitor_bench.evaluation.frames import load_planner_frames, PlannerFrames
from riskmonitor_bench.sim import generate
from riskmonitor_bench.sim.episode import FrameOutput

REPO = Path(__file__).resolve().parents[2]
SAMPLE_BAG = REPO / 'bags' / 'sample_test'
STEPS = np.arange(1, 7)[:, None]  # horizon steps k = 1..6
PLAN = np.c_[5.0 * STEPS, 0 * STEPS]  # straight ahead at 10 m/s, (6, 2)
N_M = 2  # modes per agent of the hand-built scenes


def _agent(start, step, heading, size=(5.0, 2.0)):
    """Return (box (5,), trajectory (6, 2)) of an agent moving `step` m per horizon step."""
    start, step = np.asarray(start, float), np.asarray(step, float)
    return np.r_[start, size, heading], start + STEPS * step


# An oncoming car in the ego lane: at step 4 both are at x = 20.
ONCOMING = _agent((40.0, 0.0), (-5.0, 0.0), np.pi)
# A car 30 m to the left driving away from the road.
AWAY = _agent((0.0, 30.0), (0.0, 5.0), np.pi / 2)


def _frames(scenes, plans=None):
    """Return PlannerFrames of scenes, each a list of (box, [(mode trajectory, score)])."""
    n = len(scenes)
    boxes = [np.array([box for box, _ in agents], np.float32).reshape(-1, 5)
             for agents in scenes]
    trajectories = [np.array([[t for t, _ in modes] for _, modes in agents],
                             np.float32).reshape(len(agents), N_M, 6, 2) for agents in scenes]
    scores = [np.array([[s for _, s in modes] for _, modes in agents],
                       np.float32).reshape(len(agents), N_M) for agents in scenes]
    plans = np.repeat(PLAN[None], n, axis=0) if plans is None else plans
    return PlannerFrames(
        stamp_ns=np.arange(n, dtype=np.int64), plan_token=np.zeros((n, 256), np.float32),
        plan_waypoints=plans.astype(np.float32), trajectories=trajectories,
        mode_scores=scores, agent_boxes=boxes, collision_loss=np.zeros(n, np.float32),
        bag_index=np.zeros(n, np.int32), sequence=np.zeros(n, np.int64),
        scene=np.full(n, 'hand-built'), scenario_type=np.full(n, 'unknown'))


def _single(agent):
    """Return one agent whose top mode (score 0.98) is `agent`'s trajectory, the other far."""
    box, trajectory = agent
    return [(box, [(trajectory, 0.98), (trajectory + 200.0, 0.02)])]


def _cut_in(weight):
    """Return an agent in the next lane whose mode of `weight` cuts into the ego lane."""
    box = np.r_[40.0, 8.0, 5.0, 2.0, np.pi]
    passing = box[:2] + STEPS * np.array([-5.0, 0.0])  # stays 8 m to the left
    cut_in = box[:2] + STEPS * np.array([-5.0, -2.0])  # at (20, 0) at step 4
    return [(box, [(passing, 1.0 - weight), (cut_in, weight)])]


SCENES = _frames([_single(ONCOMING), _single(AWAY), _cut_in(0.1), []])


def test_rbd_flags_an_agent_driving_into_the_plan_and_nothing_else():
    loss = baselines.RBD().score(SCENES)
    assert loss.dtype == np.float64 and loss.shape == (4,)
    assert loss[0] > 0.5  # several steps of overlap
    assert loss[1] == loss[3] == 0.0  # moving away; no agents at all
    assert loss[2] == 0.0  # the colliding mode has score 0.1: not the top mode
    assert baselines.RBD(mode='all').score(SCENES)[2] > 0


def test_rbd_indicator_is_a_hard_probability():
    method = baselines.RBD(indicator=True)
    assert method.is_probability and not baselines.RBD().is_probability
    assert method.score(SCENES).tolist() == [1.0, 0.0, 0.0, 0.0]


def test_boxes_follow_the_direction_of_travel_unless_standing():
    box = torch.tensor([[0.0, 0.0, 4.0, 1.5, 0.3]], dtype=torch.float64)  # (A, 5)
    moving = torch.tensor([[[[0.0, 2.0], [0.0, 4.0], [0.05, 4.0]]]], dtype=torch.float64)
    out = geometry.boxes_along_trajectories(moving, box)  # (A, N_m, T, 5)
    assert out.shape == (1, 1, 3, 5)
    assert torch.allclose(out[0, 0, :, 4], torch.tensor([np.pi / 2, np.pi / 2, 0.3],
                                                        dtype=torch.float64))
    assert torch.equal(out[0, 0, :, 2:4], box[0, 2:4].expand(3, 2))


def test_gmm_probability_is_high_for_a_collision_course_and_tiny_otherwise():
    risk = baselines.GMM(sigma0=0.05).score(SCENES)
    assert risk[0] > 0.9
    assert risk[1] < 1e-6 and risk[3] == 0.0
    assert 0.05 < risk[2] < 0.2  # about the 0.1 weight of the cutting-in mode
    assert np.all((risk >= 0) & (risk <= 1))


def test_gmm_risk_grows_with_the_weight_of_the_colliding_mode():
    frames = _frames([_cut_in(w) for w in (0.02, 0.1, 0.3, 0.6, 0.9)])
    risk = baselines.GMM(sigma0=1.0).score(frames)
    assert np.all(np.diff(risk) > 0)


def test_box_mass_matches_monte_carlo():
    rng = np.random.default_rng(0)
    mean, variance = np.array([1.3, -0.4]), 2.5
    center, heading, half = np.array([0.5, 0.2]), 0.7, np.array([2.0, 1.0])
    samples = mean + np.sqrt(variance) * rng.standard_normal((200_000, 2))
    offset = samples - center
    along = offset[:, 0] * np.cos(heading) + offset[:, 1] * np.sin(heading)
    across = -offset[:, 0] * np.sin(heading) + offset[:, 1] * np.cos(heading)
    inside = (np.abs(along) <= half[0]) & (np.abs(across) <= half[1])
    mass = geometry.gaussian_box_mass(
        torch.tensor(mean), torch.tensor(variance), torch.tensor(center), torch.tensor(heading),
        torch.tensor(half))
    assert 0.2 < inside.mean() < 0.6  # a case where a wrong rotation would show
    assert abs(float(mass) - inside.mean()) < 0.005


def test_box_mass_of_a_huge_box_is_one_and_far_masses_stay_ordered():
    mean = torch.tensor([[3.0, -2.0], [20.0, 0.0], [30.0, 0.0]], dtype=torch.float64)
    mass = geometry.gaussian_box_mass(mean, torch.tensor(1.0, dtype=torch.float64),
                                      torch.zeros(2, dtype=torch.float64),
                                      torch.tensor(0.4, dtype=torch.float64),
                                      torch.tensor([1e4, 1e4], dtype=torch.float64))
    assert float(mass[0]) == pytest.approx(1.0, abs=1e-12)
    small = geometry.gaussian_box_mass(mean, torch.tensor(1.0, dtype=torch.float64),
                                       torch.zeros(2, dtype=torch.float64),
                                       torch.tensor(0.0, dtype=torch.float64),
                                       torch.tensor([1.0, 1.0], dtype=torch.float64))
    assert 0 < float(small[2]) < float(small[1]) < 1e-50  # no 1 - 1 = 0 in the tail


def test_gmm_fit_picks_the_sigma_with_the_best_validation_ap():
    # Positive: an agent inside the ego box at step 1 only. Negative: an agent just outside it
    # (3.5 m to the side) for the whole horizon, which a wide Gaussian ranks higher.
    hit = _agent((5.0, 0.0), (40.0, 40.0), 0.0)
    hit[1][0] = (5.0, 0.0)
    near = _agent((0.0, 3.5), (5.0, 0.0), 0.0)
    val = _frames([_single(hit), _single(near)] * 3)
    val.collision_loss[:] = [1.0, 0.0] * 3
    method = baselines.GMM(sigma0_grid=(0.05, 20.0))
    method.fit(val)
    assert method.sigma0 == 0.05
    assert method.validation_ap[0.05] == 1.0 > method.validation_ap[20.0]


@pytest.fixture(scope='module')
def sample_frames():
    return load_planner_frames([SAMPLE_BAG])


@pytest.fixture(scope='module')
def mc_dropout():
    return baselines.MCDropout(k=8, seed=0)


def test_mc_dropout_spread_is_zero_without_dropout_only(sample_frames, mc_dropout):
    off = baselines.MCDropout(k=8, dropout=0.0)
    assert np.all(off.score(sample_frames) == 0.0)
    assert np.all(mc_dropout.score(sample_frames) > 0.0)
    # Without dropout, the plan head on the stored (bfloat16) token reproduces the plan.
    ends = off.endpoints(torch.from_numpy(sample_frames.plan_token))
    assert ends.shape == (len(sample_frames), 8, 2)
    assert np.allclose(ends[:, 0].numpy(), sample_frames.plan_waypoints[:, -1], atol=0.1)


def test_mc_dropout_is_deterministic_under_its_seed(sample_frames, mc_dropout):
    first = mc_dropout.score(sample_frames)
    assert np.array_equal(first, mc_dropout.score(sample_frames))
    assert not np.array_equal(first, baselines.MCDropout(k=8, seed=1).score(sample_frames))
    assert not mc_dropout.model.plan_head.training  # dropout is off again after scoring


def test_mc_dropout_measures_both_costs(mc_dropout):
    cost = mc_dropout.cost_per_frame_ms(n_agents=4, repeats=2)
    assert cost['k'] == 8 and cost['n_agents'] == 4
    assert min(cost['plan_head_ms'], cost['full_planner_ms'],
               cost['full_planner_batched_ms']) > 0


def test_every_baseline_scores_real_frames(sample_frames):
    for name, make in baselines.BASELINES.items():
        method = make()
        method.fit(sample_frames)
        scores = method.score(sample_frames)
        assert scores.shape == (len(sample_frames),) and np.all(np.isfinite(scores)), name
        if method.is_probability:
            assert np.all((scores >= 0) & (scores <= 1)), name


def test_frames_line_up_with_the_token_dataset(sample_frames):
    data = dataset.load_dataset([SAMPLE_BAG])
    assert np.array_equal(sample_frames.stamp_ns, data.stamp_ns)
    assert np.array_equal(sample_frames.labels, data.labels)
    assert np.array_equal(sample_frames.sequence, data.sequence)
    assert np.array_equal(sample_frames.n_agents(), data.n_agents())
    runs = json.loads(bag.read_info(SAMPLE_BAG).custom_data[generate.META_RUNS])
    for run in runs:
        inside = (sample_frames.stamp_ns >= run['start_ns']) & (
            sample_frames.stamp_ns <= run['end_ns'])
        assert inside.sum() == run['frames']
        assert set(sample_frames.scene[inside]) == {run['scene']}
        assert set(sample_frames.scenario_type[inside]) == {run['scenario_type']}
    collided = sample_frames.subset(sample_frames.labels)
    assert len(collided) == int(data.labels.sum()) and collided.labels.all()


def _output(n_agents, rng):
    """Return a FrameOutput of random planner outputs with n_agents agents."""
    return FrameOutput(
        time_s=0.0, plan_token=rng.standard_normal(16), plan_waypoints=PLAN.copy(),
        motion_tokens=rng.standard_normal((n_agents, 2, 16)),
        trajectories=rng.standard_normal((n_agents, 2, 6, 2)),
        mode_scores=np.full((n_agents, 2), 0.5), agent_boxes=rng.standard_normal((n_agents, 5)))


def _write_bag(path, stamps_s, runs=None, drop=None):
    """Write a token bag of random frames at stamps_s; `drop` = (frame, topic) to leave out."""
    custom = {bag.META_N_MODES: '2', bag.META_D: '16'}
    if runs is not None:
        custom[generate.META_RUNS] = json.dumps(runs)
    rng = np.random.default_rng(0)
    with bag.BagWriter(path, custom_data=custom) as writer:
        for i, stamp_s in enumerate(stamps_s):
            out = _output(i % 3, rng)
            steps = np.zeros(len(out.plan_waypoints))
            steps[-1] = i % 2
            tensors = generate.frame_tensors(out, float(i % 2), steps)
            if drop is not None and drop[0] == i:
                del tensors[drop[1]]
            writer.write_frame(int(stamp_s * 1e9), tensors)


def test_frames_outside_the_runs_table_get_a_sequence_scene(tmp_path):
    # Two drives 5 s apart; the runs table names only the first.
    _write_bag(tmp_path / 'drives', [0.0, 0.5, 1.0, 6.0, 6.5],
               runs=[{'start_ns': 0, 'end_ns': 10**9, 'scene': 'side-1', 'scenario_type': 'side'}])
    _write_bag(tmp_path / 'plain', [0.0, 0.5])
    frames = load_planner_frames([tmp_path / 'drives', tmp_path / 'plain'])
    assert frames.scene.tolist() == ['side-1'] * 3 + ['drives/seq1'] * 2 + ['plain/seq0'] * 2
    assert frames.scenario_type.tolist() == ['side'] * 3 + ['unknown'] * 4
    assert frames.sequence.tolist() == [0, 0, 0, 1, 1, 2, 2]
    assert frames.bag_index.tolist() == [0] * 5 + [1] * 2
    assert [t.shape for t in frames.trajectories[:3]] == [(0, 2, 6, 2), (1, 2, 6, 2),
                                                          (2, 2, 6, 2)]
    data = dataset.load_dataset([tmp_path / 'drives', tmp_path / 'plain'])
    assert np.array_equal(frames.stamp_ns, data.stamp_ns)
    assert np.array_equal(frames.labels, data.labels)


def test_a_frame_without_agent_boxes_is_an_error_naming_bag_and_stamp(tmp_path):
    _write_bag(tmp_path / 'holey', [0.0, 0.5, 1.0], drop=(1, bag.AGENT_BOXES_TOPIC))
    with pytest.raises(bag.BagError, match=r'holey.*stamp 500000000 has no '
                                           + bag.AGENT_BOXES_TOPIC):
        load_planner_frames([tmp_path / 'holey'])
