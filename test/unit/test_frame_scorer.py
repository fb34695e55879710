"""RiskScorer, the node's per-frame scoring, at both precisions: no ROS."""
import numpy as np
import pytest
import torch

from riskmonitor_ros.checkpoint import load_checkpoint, save_checkpoint
from riskmonitor_ros.model import build_model, ModelConfig, predict_risk
from riskmonitor_ros.frame_scorer import RiskScorer
from riskmonitor_ros.resources import DEFAULT_CHECKPOINT


@pytest.fixture(scope='module')
def ckpt(tmp_path_factory):
    torch.manual_seed(0)
    path = tmp_path_factory.mktemp('scorer') / 'rm.safetensors'
    save_checkpoint(path, build_model(ModelConfig(d=32, n_modes=6, n_members=3, n_heads=4,
                                                  ffn_dim=32, hidden_dim=16)), 0.5)
    return path


def frames(d, n_modes, agents=(0, 1, 7, 50)):
    rng = np.random.default_rng(1)
    return [(rng.standard_normal(d).astype(np.float32),
             rng.standard_normal((n, n_modes, d)).astype(np.float32)) for n in agents]


def test_fp32_scores_are_the_checkpoints_model(ckpt):
    scorer = RiskScorer(ckpt, precision='fp32')
    assert scorer.precision == 'fp32'
    model, _ = load_checkpoint(ckpt)  # as trained; the scorer runs its folded copy
    for plan, motion in frames(scorer.d, scorer.n_modes):
        risk, members = scorer.score(plan, motion)
        want, want_members = predict_risk(
            model, torch.from_numpy(plan)[None], torch.from_numpy(motion)[None],
            torch.ones(1, motion.shape[0], dtype=torch.bool))
        assert risk == pytest.approx(float(want[0]), abs=1e-6)
        np.testing.assert_allclose(members, want_members[:, 0].numpy(), atol=1e-6)
        assert risk == pytest.approx(members.mean(), abs=1e-7)


def test_bf16_casts_the_weights_once_and_stays_close_to_fp32():
    fp32 = RiskScorer(DEFAULT_CHECKPOINT, precision='fp32')
    bf16 = RiskScorer(DEFAULT_CHECKPOINT, precision='bf16')
    assert {p.dtype for p in bf16.graph.graph.model.parameters()} == {torch.bfloat16}
    risk_diffs, member_diffs = [], []
    for plan, motion in frames(fp32.d, fp32.n_modes):
        (a, a_members), (b, b_members) = fp32.score(plan, motion), bf16.score(plan, motion)
        assert isinstance(b, float) and b_members.dtype == np.float64
        risk_diffs.append(abs(a - b))
        member_diffs += list(np.abs(a_members - b_members))
    # docs/design.md: with the bundled (calibrated) checkpoint bf16 risks stay within 6e-3 of
    # fp32, a member's within 1e-2 (5.2e-3 and 9.5e-3 at most on the sample bags).
    assert max(risk_diffs) <= 6e-3 and max(member_diffs) <= 1e-2, (risk_diffs, member_diffs)
    assert max(risk_diffs) > 0  # and the precision did change the arithmetic


def test_auto_resolves_and_a_bad_precision_is_refused(ckpt):
    assert RiskScorer(ckpt).precision in ('bf16', 'fp32')
    with pytest.raises(ValueError, match='precision must be one of'):
        RiskScorer(ckpt, precision='fp16')


@pytest.mark.parametrize('bf16_may_pay', [False, True])
def test_auto_times_bf16_only_where_its_probe_passes(ckpt, monkeypatch, bf16_may_pay):
    # Emulated bf16 is never the faster and building its graph is slow: where the matrix-product
    # probe says bf16 is emulated, auto keeps fp32 untimed; else it times both and keeps one.
    from riskmonitor_ros import frame_scorer
    monkeypatch.setattr(frame_scorer, 'bf16_may_pay', lambda cfg, device: bf16_may_pay)
    scorer = RiskScorer(ckpt)
    if bf16_may_pay:
        assert set(scorer.timings) == {'fp32', 'bf16'} and '(auto: ' in scorer.describe()
    else:
        assert scorer.timings == {} and scorer.precision == 'fp32'
        assert scorer.describe() == 'torch fp32'
