"""The folded inference RiskMonitor against the trained module it was folded from: no ROS."""
import pytest
import torch

from riskmonitor_ros.inference import FoldedRiskMonitor, inference_model
from riskmonitor_ros.model import broadcast_members, build_model, ModelConfig, predict_risk

TINY = dict(d=16, n_modes=3, n_members=3, n_heads=4, ffn_dim=32, hidden_dim=24)


def _trained_like(cfg, seed=0):
    """A model whose weights are far from their initialisation, like a trained one."""
    torch.manual_seed(seed)
    model = build_model(cfg)
    with torch.no_grad():
        for p in model.parameters():
            p.add_(0.3 * torch.randn_like(p))
    return model


def _frames(b=6, a=5, d=16, n_m=3, seed=1):
    g = torch.Generator().manual_seed(seed)
    plan, motion = torch.randn(b, d, generator=g), torch.randn(b, a, n_m, d, generator=g)
    mask = torch.ones(b, a, dtype=torch.bool)
    mask[1, 2:] = False  # padding
    mask[2] = False  # a frame whose agents are all padding
    return plan, motion, mask


@pytest.mark.parametrize('inputs', ['plan+motion', 'plan', 'motion'])
@pytest.mark.parametrize('n_layers', [1, 2])
def test_folded_fp32_equals_the_trained_model(inputs, n_layers):
    model = _trained_like(ModelConfig(inputs=inputs, n_layers=n_layers, **TINY))
    folded = inference_model(model, 'fp32')
    assert isinstance(folded, FoldedRiskMonitor)
    for a in (0, 1, 5):
        frames = _frames(a=a)
        want, want_members = predict_risk(model, *frames)
        got, got_members = predict_risk(folded, *frames)
        torch.testing.assert_close(got_members, want_members, atol=1e-6, rtol=0)
        torch.testing.assert_close(got, want, atol=1e-6, rtol=0)
    assert want_members.std() > 0.05  # the members' risks are spread: a real comparison


def test_folded_reads_every_agent_and_ignores_padding():
    model = _trained_like(ModelConfig(**TINY))
    folded = inference_model(model, 'fp32')
    plan, motion, mask = _frames()
    base, _ = predict_risk(folded, plan, motion, mask)
    moved = motion.clone()
    moved[0, 4] += 1.0  # a real agent of frame 0
    moved[1, 3] += 1.0  # a padded slot of frame 1
    risk, _ = predict_risk(folded, plan, moved, mask)
    assert abs(float(risk[0] - base[0])) > 1e-4
    assert float(risk[1]) == pytest.approx(float(base[1]), abs=1e-7)


def test_folded_bf16_stays_close_and_is_bf16_throughout():
    model = _trained_like(ModelConfig(**TINY))
    folded = inference_model(model, 'bf16')
    tensors = [*folded.parameters(), *folded.buffers()]
    assert {t.dtype for t in tensors} == {torch.bfloat16}
    plan, motion, mask = _frames()
    want, want_members = predict_risk(model, plan, motion, mask)
    got, got_members = predict_risk(folded, plan.bfloat16(), motion.bfloat16(), mask)
    # docs/design.md: weights this far from their initialisation drift further in bf16 than
    # the bundled checkpoint's (1e-3). Measured on these frames 2.4e-3 for the ensemble risk
    # and 6.0e-3 for a member's: asserted with margins of 1.7.
    assert float((got - want).abs().max()) <= 4e-3
    assert float((got_members - want_members).abs().max()) <= 1e-2
    assert float((got - want).abs().max()) > 0  # bf16 did change the arithmetic


def test_folding_copies_and_refuses_training():
    model = _trained_like(ModelConfig(**TINY))
    frames = _frames()
    folded = inference_model(model, 'fp32')
    before, _ = predict_risk(folded, *frames)
    with torch.no_grad():
        model.fuser_out.weight.mul_(2.0)  # the trained model moves on; the folded copy does not
    after, _ = predict_risk(folded, *frames)
    assert torch.equal(before, after)
    assert not torch.allclose(predict_risk(model, *frames)[0], before)
    folded.train()
    with pytest.raises(RuntimeError, match='for inference'):
        folded(*broadcast_members(3, *frames))
    with pytest.raises(ValueError, match='precision'):
        inference_model(model, 'fp16')


def test_lpfcn_is_copied_but_not_folded():
    model = _trained_like(ModelConfig(model='lpfcn', **TINY))
    copy = inference_model(model, 'fp32')
    assert type(copy) is type(model) and copy is not model
    frames = _frames()
    assert torch.equal(predict_risk(copy, *frames)[0], predict_risk(model, *frames)[0])
