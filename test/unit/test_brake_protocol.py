"""One brake protocol for every closed-loop score: the node's brake policy, or frame by frame.

Every row of the closed loop is a PolicySpec (planner variant, score, threshold) built in the
workers; every score brakes through policies.ScoreBrake with the caller's BrakeSettings.
"""
from dataclasses import asdict, replace
import pickle
from types import SimpleNamespace

import numpy as np
import pytest

from riskmonitor_ros.brake import BrakePolicy, brake_series, BrakeSettings
from riskmonitor_ros.checkpoint import read_checkpoint_info, save_checkpoint
from riskmonitor_ros.model import build_model, ModelConfig
from riskmonitor_bench.evaluation import baselines, closed_loop
from riskmonitor_bench.evaluation.closed_loop import PolicySpec
from riskmonitor_bench.evaluation.frames import PlannerFrames
from riskmonitor_bench.resources import DEFAULT_CHECKPOINT
from riskmonitor_bench.sim import policies, scenarios
from riskmonitor_bench.sim.episode import FrameContext
from riskmonitor_bench.sim.planner import bf16_round

SETTINGS = BrakeSettings(hysteresis=0.3, engage_frames=2, min_hold_s=1.0)
TIMES_S = 0.5 * np.arange(40)
TIMING = ('wall_s', 'policy_ms_per_frame', 'uopt_ms_per_frame')  # what may differ between runs


class Replay:
    """A score that replays a series, one value per frame."""

    def __init__(self, values):
        self.values, self.resets = list(values), 0

    def reset(self):
        self.resets += 1
        self.k = 0

    def __call__(self, out, context):
        self.k += 1
        return self.values[self.k - 1]


def _decide(brake, n):
    return [brake(None, FrameContext(k, TIMES_S[k], 10.0, None)) for k in range(n)]


def _scores(rng, high=1.0, avoid=()):
    """Return 40 scores in [0, high), none within 1e-3 of the values in `avoid`."""
    values = rng.uniform(0.0, high, 40)
    for a in avoid:
        values[np.abs(values - a) < 1e-3] += 2e-3
    return values


def test_a_score_brakes_as_the_node_brake_policy_decides():
    rng = np.random.default_rng(0)
    values = _scores(rng)
    brake = policies.ScoreBrake(Replay(values), 0.4, SETTINGS)
    assert _decide(brake, 40) == brake_series(values, TIMES_S, replace(SETTINGS, threshold=0.4))
    assert brake.risks == list(values) and brake.brakes == _decide(brake, 40)
    assert brake.settings_record() == {**asdict(SETTINGS), 'threshold': 0.4}


def test_per_frame_decides_each_frame_alone():
    rng = np.random.default_rng(1)
    values = _scores(rng)
    brake = policies.ScoreBrake(Replay(values), 0.4, SETTINGS, per_frame=True)
    decisions = _decide(brake, 40)
    assert decisions == list(values >= 0.4) and brake.settings_record() is None
    # The order of the frames does not matter, and the degenerate policy decides the same.
    order = rng.permutation(40)
    shuffled = policies.ScoreBrake(Replay(values[order]), 0.4, SETTINGS, per_frame=True)
    assert _decide(shuffled, 40) == [decisions[k] for k in order]
    degenerate = BrakeSettings(threshold=0.4, hysteresis=0.0, engage_frames=1, min_hold_s=0.0)
    assert decisions == brake_series(values, TIMES_S, degenerate)
    # The brake policy's own settings would decide otherwise on this series.
    assert decisions != _decide(policies.ScoreBrake(Replay(values), 0.4, SETTINGS), 40)


def test_a_threshold_over_one_keeps_the_policy_relative():
    # RBD's score is a loss: its threshold may be 3 m. The decisions are those of the same
    # series scaled into [0, 1], with the threshold scaled alike (hysteresis is relative).
    rng = np.random.default_rng(2)
    values = _scores(rng, 6.0, avoid=(3.0, 3.0 * (1 - SETTINGS.hysteresis)))
    brake = policies.ScoreBrake(Replay(values), 3.0, SETTINGS)
    decisions = _decide(brake, 40)
    assert decisions == brake_series(values / 8.0, TIMES_S, replace(SETTINGS, threshold=0.375))
    assert any(decisions) and not all(decisions)
    assert brake.threshold == 3.0 and brake.settings_record()['threshold'] == 3.0
    with pytest.raises(ValueError, match='threshold'):
        policies.ScoreBrake(Replay(values), -0.1, SETTINGS)


def test_every_run_starts_afresh():
    score = Replay([0.9, 0.9, 0.9, 0.0])
    brake = policies.ScoreBrake(score, 0.5, SETTINGS)
    assert _decide(brake, 3) == [False, True, True]
    assert _decide(brake, 1) == [False]  # frame 0 again: a new run, the brake released
    assert score.resets == 3 and brake.risks == [0.9]  # construction, then two runs


def test_specs_are_small_picklable_and_checked():
    ckpt = str(DEFAULT_CHECKPOINT)
    specs = [PolicySpec(), PolicySpec(planner='uopt'), PolicySpec('riskmonitor', checkpoint=ckpt),
             PolicySpec('riskmonitor', 0.3, ckpt, planner='uopt'),
             PolicySpec('gmm', 0.2, sigma0=0.08, per_frame=True), PolicySpec('rbd', 2.5),
             PolicySpec('corridor'), PolicySpec('oracle', name='oracle (true label)')]
    assert [s.name for s in specs] == [
        'planner', 'uopt', 'riskmonitor', 'uopt+riskmonitor', 'gmm[per_frame]', 'rbd',
        'corridor', 'oracle (true label)']
    assert pickle.loads(pickle.dumps(specs)) == specs
    assert specs[6].threshold == specs[7].threshold == policies.INDICATOR_THRESHOLD
    assert closed_loop.as_spec('riskmonitor', ckpt, 0.25) == PolicySpec('riskmonitor', 0.25, ckpt)
    assert closed_loop.as_spec('planner') == PolicySpec()
    for bad in (dict(score='autopilot'), dict(score='rbd'), dict(score='gmm', threshold=0.5),
                dict(score='riskmonitor'), dict(score='corridor', checkpoint=ckpt),
                dict(threshold=0.5), dict(per_frame=True), dict(planner='uniad'),
                dict(score='rbd', threshold=-1.0), dict(score='rbd', threshold=1.0, sigma0=1.0)):
        with pytest.raises(ValueError):
            PolicySpec(**bad)
    with pytest.raises(ValueError, match='unknown policy'):
        closed_loop.as_spec('autopilot')


def _lpfcn_checkpoint(path):
    cfg = ModelConfig(model='lpfcn', n_members=2, hidden_dim=16)
    save_checkpoint(path, build_model(cfg).eval(), 0.6)
    return str(path)


def test_every_score_brakes_through_the_same_settings(tmp_path):
    lpfcn = _lpfcn_checkpoint(tmp_path / 'lpfcn.safetensors')
    specs = [PolicySpec('riskmonitor', checkpoint=str(DEFAULT_CHECKPOINT)),
             PolicySpec('lpfcn', 0.7, lpfcn), PolicySpec('rbd', 2.0), PolicySpec('rbd_all', 0.3),
             PolicySpec('gmm', 0.2, sigma0=0.08), PolicySpec('corridor'), PolicySpec('oracle'),
             PolicySpec('oracle', planner='uopt'), PolicySpec('corridor', per_frame=True)]
    shared = {}
    brakes = [closed_loop.make_brake(spec, SETTINGS, shared) for spec in specs]
    assert isinstance(closed_loop.make_brake(PolicySpec(), SETTINGS), policies.NoBrake)
    assert all(isinstance(b, policies.ScoreBrake) for b in brakes)
    for spec, brake in zip(specs[:-1], brakes[:-1]):
        record = brake.settings_record()
        assert {k: v for k, v in record.items() if k != 'threshold'} == {
            k: v for k, v in asdict(SETTINGS).items() if k != 'threshold'}
        assert record['threshold'] == brake.threshold
    assert brakes[0].threshold == read_checkpoint_info(DEFAULT_CHECKPOINT).threshold
    assert [b.threshold for b in brakes[1:]] == [0.7, 2.0, 0.3, 0.2, 0.5, 0.5, 0.5, 0.5]
    assert brakes[6].score is brakes[7].score and len(shared) == 7  # one oracle per worker
    assert brakes[-1].per_frame and brakes[-1].settings is None
    with pytest.raises(ValueError, match="'lpfcn' model"):
        closed_loop.make_brake(PolicySpec('riskmonitor', checkpoint=lpfcn))


def _output(rng, n_agents):
    """Return a FrameOutput-like frame: a straight plan, agents ahead and their modes."""
    steps = np.arange(1, 7)[:, None]
    boxes = np.c_[rng.uniform(5, 40, n_agents), rng.uniform(-4, 4, n_agents),
                  np.full(n_agents, 4.5), np.full(n_agents, 1.9), rng.normal(0, 0.2, n_agents)]
    velocity = rng.normal(0, 3, (n_agents, 6, 1, 2))
    trajectories = boxes[:, None, None, :2] + velocity * steps * 0.5
    return SimpleNamespace(
        plan_token=rng.normal(size=256).astype(np.float32),
        motion_tokens=rng.normal(size=(n_agents, 6, 256)).astype(np.float32),
        plan_waypoints=np.c_[5.0 * steps, 0.1 * steps].astype(np.float32),
        trajectories=trajectories.astype(np.float32),
        mode_scores=rng.dirichlet(np.ones(6), n_agents).astype(np.float32),
        agent_boxes=boxes.astype(np.float32))


def _frames(outputs):
    n = len(outputs)
    return PlannerFrames(
        stamp_ns=np.arange(n, dtype=np.int64),
        plan_token=np.stack([o.plan_token for o in outputs]),
        plan_waypoints=np.stack([o.plan_waypoints for o in outputs]),
        trajectories=[o.trajectories for o in outputs],
        mode_scores=[o.mode_scores for o in outputs],
        agent_boxes=[o.agent_boxes for o in outputs], collision_loss=np.zeros(n, np.float32),
        bag_index=np.zeros(n, np.int32), sequence=np.zeros(n, np.int64),
        scene=np.full(n, 'hand-built'), scenario_type=np.full(n, 'unknown'))


def test_baseline_scores_of_one_frame_are_their_batch_scores(tmp_path):
    rng = np.random.default_rng(3)
    outputs = [_output(rng, n) for n in (0, 1, 3, 8, 16)]
    frames = _frames(outputs)
    for method in (baselines.RBD(), baselines.RBD(mode='all'), baselines.GMM(sigma0=0.3)):
        score = closed_loop.BaselineScore(method)
        batch = method.score(frames)
        assert batch.any()  # some frames collide with something
        # The same up to summation order (a batch pads every frame to its most agents).
        assert [score(o) for o in outputs] == pytest.approx(batch.tolist(), rel=1e-12)
    # The learned scores read the bf16-rounded tokens, as the node does.
    lpfcn = policies.TokenRisk(_lpfcn_checkpoint(tmp_path / 'lpfcn.safetensors'), 'lpfcn')
    out = outputs[3]
    assert lpfcn(out) == lpfcn.scorer.score(bf16_round(out.plan_token),
                                            bf16_round(out.motion_tokens))[0]


def _comparable(record):
    return {k: v for k, v in record.items() if k not in TIMING}


def test_closed_loop_rows_share_the_protocol_and_runs():
    # An obstacle that the default world's (`uniad`) stack perceives in time for U-opt to move
    # plans (in stationary-00 it never sees it with a positive loss).
    scene = scenarios.scene('stationary-02')
    assert scene.actor == 'obstacle'
    ckpt = str(DEFAULT_CHECKPOINT)
    specs = [PolicySpec(), PolicySpec(planner='uopt'), PolicySpec('riskmonitor', checkpoint=ckpt),
             PolicySpec('riskmonitor', checkpoint=ckpt, planner='uopt'),
             PolicySpec('riskmonitor', checkpoint=ckpt, per_frame=True), PolicySpec('rbd', 1.5)]
    args = ('test', 'stationary', 1, specs)
    kwargs = dict(workers=1, progress=False, brake_settings=SETTINGS, scenes=[scene.name])
    records = closed_loop.run_closed_loop(*args, **kwargs)
    assert [r['policy'] for r in records] == [s.name for s in specs]
    assert len({(r['scene'], r['seed']) for r in records}) == 1
    by_name = {r['policy']: r for r in records}
    for r in records:
        assert r['planner'] == ('uopt' if r['policy'].startswith('uopt') else 'planner')
        assert (r['uopt_settings'] is None) == (r['planner'] == 'planner')
        if r['score'] == 'none':
            assert r['decision'] is None and r['brake_settings'] is None
            assert r['braked_frames'] == 0
            continue
        times = 0.5 * np.arange(r['frames'])
        if r['decision'] == 'per_frame':
            assert r['brake_settings'] is None
            assert r['brakes'] == [risk >= r['threshold'] for risk in r['risks']]
        else:
            assert r['brake_settings'] == {**asdict(SETTINGS), 'threshold': r['threshold']}
            expected = []
            policy = BrakePolicy(replace(SETTINGS, threshold=min(r['threshold'], 1.0)))
            for risk, t in zip(r['risks'], times):
                expected.append(policy.update(risk / max(r['threshold'], 1.0), t))
            assert r['brakes'] == expected
        assert sum(r['brakes']) == r['braked_frames']
    # U-opt ran on its rows and moved some plans; the monitor on top of it read the same
    # tokens at the first frame (the same situation before anything differs).
    uopt = by_name['uopt']
    assert len(uopt['uopt_initial_loss']) == uopt['frames'] and uopt['uopt_ms_per_frame'] > 0
    assert any(a < b for a, b in zip(uopt['uopt_final_loss'], uopt['uopt_initial_loss']))
    assert by_name['uopt+riskmonitor']['risks'][0] == by_name['riskmonitor']['risks'][0]
    # Deterministic under the seeds, and the same from forkserver workers (picklable specs).
    again = closed_loop.run_closed_loop(*args, **{**kwargs, 'workers': 2})
    assert [_comparable(r) for r in again] == [_comparable(r) for r in records]


def _horizon_checkpoint(path):
    """Write an untrained RiskMonitor with time-to-collision horizons at 1, 2 and 3 s."""
    cfg = ModelConfig(n_members=2, horizon_steps=(2, 4, 6))
    save_checkpoint(path, build_model(cfg).eval(), 0.4)
    return str(path)


def test_a_learned_score_on_a_horizon_reads_that_horizons_risk(tmp_path):
    ckpt = _horizon_checkpoint(tmp_path / 'h.safetensors')
    out = _output(np.random.default_rng(4), 3)
    whole, near = policies.TokenRisk(ckpt), policies.TokenRisk(ckpt, horizon_s=1.0)
    risk, _, horizons = whole.scorer.score_all(bf16_round(out.plan_token),
                                               bf16_round(out.motion_tokens))
    assert whole(out) == pytest.approx(risk, abs=1e-6)
    assert near(out) == pytest.approx(horizons[0], abs=1e-6) and near(out) <= whole(out) + 1e-6
    spec = PolicySpec('riskmonitor', checkpoint=ckpt, horizon_s=1.0)
    assert spec.name == 'riskmonitor@1s'
    shared = {}
    brakes = [closed_loop.make_brake(s, SETTINGS, shared)
              for s in (spec, PolicySpec('riskmonitor', checkpoint=ckpt))]
    assert len(shared) == 2 and brakes[0].score.horizon == 0 and brakes[1].score.horizon is None
    assert brakes[0].threshold == brakes[1].threshold == pytest.approx(0.4)
    with pytest.raises(ValueError, match='no 1.5 s horizon; its horizons: 1 s, 2 s, 3 s'):
        policies.TokenRisk(ckpt, horizon_s=1.5)
    with pytest.raises(ValueError, match='has no 1 s horizon; its horizons: none'):
        policies.TokenRisk(_lpfcn_checkpoint(tmp_path / 'lpfcn.safetensors'), horizon_s=1.0)
    with pytest.raises(ValueError, match='horizon_s goes with the learned scores'):
        PolicySpec('corridor', horizon_s=1.0)
