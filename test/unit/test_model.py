import pytest
import torch

from riskmonitor_ros.imbalance import draw_mixup, mixup
from riskmonitor_ros.model import broadcast_members, build_model, ModelConfig, predict_risk

TINY = dict(d=16, n_modes=3, n_members=3, n_heads=4, ffn_dim=32, hidden_dim=16)


def _inputs(b=4, a=5, d=16, n_m=3, seed=0):
    g = torch.Generator().manual_seed(seed)
    plan = torch.randn(b, d, generator=g)
    motion = torch.randn(b, a, n_m, d, generator=g)
    mask = torch.ones(b, a, dtype=torch.bool)
    return plan, motion, mask


@pytest.mark.parametrize('kind', ['riskmonitor', 'lpfcn'])
def test_shapes_and_range(kind):
    torch.manual_seed(0)
    model = build_model(ModelConfig(model=kind, **TINY))
    risk, members = predict_risk(model, *_inputs())
    assert risk.shape == (4,) and members.shape == (3, 4)
    assert torch.all((members > 0) & (members < 1))
    assert torch.allclose(risk, members.mean(0))


def test_padding_is_masked_out():
    torch.manual_seed(0)
    model = build_model(ModelConfig(**TINY))
    plan, motion, mask = _inputs(b=2, a=3)
    padded = torch.cat([motion, 100 * torch.randn(2, 4, 3, 16)], dim=1)
    padded_mask = torch.cat([mask, torch.zeros(2, 4, dtype=torch.bool)], dim=1)
    r1, _ = predict_risk(model, plan, motion, mask)
    r2, _ = predict_risk(model, plan, padded, padded_mask)
    assert torch.allclose(r1, r2, atol=1e-6)


def test_no_agents_is_defined_and_equals_fully_masked():
    torch.manual_seed(0)
    model = build_model(ModelConfig(**TINY))
    plan, motion, mask = _inputs(b=2, a=3)
    empty, _ = predict_risk(model, plan, motion[:, :0], mask[:, :0])
    masked, _ = predict_risk(model, plan, motion, torch.zeros_like(mask))
    assert torch.all(torch.isfinite(empty))
    assert torch.allclose(empty, masked, atol=1e-6)
    # And the motion tokens matter when agents are present.
    present, _ = predict_risk(model, plan, motion, mask)
    assert not torch.allclose(present, empty)


def test_members_are_independent():
    torch.manual_seed(0)
    model = build_model(ModelConfig(**TINY))
    _, before = predict_risk(model, *_inputs())
    with torch.no_grad():
        model.head_out.bias[1] += 3.0  # touch member 1 only
    _, after = predict_risk(model, *_inputs())
    assert torch.allclose(before[0], after[0]) and torch.allclose(before[2], after[2])
    assert torch.all(after[1] > before[1])


def test_batched_members_equal_one_member_models():
    torch.manual_seed(0)
    cfg = ModelConfig(**TINY)
    ensemble = build_model(cfg)
    _, members = predict_risk(ensemble, *_inputs())
    single = build_model(ModelConfig(**{**TINY, 'n_members': 1}))
    for i in range(cfg.n_members):
        state = {k: v[i:i + 1] for k, v in ensemble.state_dict().items()}
        single.load_state_dict(state)
        _, alone = predict_risk(single, *_inputs())
        assert torch.allclose(alone[0], members[i], atol=1e-6)


def test_lpfcn_ignores_motion_tokens():
    torch.manual_seed(0)
    model = build_model(ModelConfig(model='lpfcn', **TINY))
    plan, motion, mask = _inputs()
    r1, _ = predict_risk(model, plan, motion, mask)
    r2, _ = predict_risk(model, plan, motion[:, :0], mask[:, :0])
    assert torch.allclose(r1, r2)


@pytest.mark.parametrize('bad,match', [
    (dict(d=10, n_heads=4), 'divisible'),
    (dict(n_members=0), 'positive'),
    (dict(model='gmm'), 'model must be'),
    (dict(dropout=1.0), 'dropout'),
])
def test_config_invariants(bad, match):
    with pytest.raises(ValueError, match=match):
        ModelConfig(**{**TINY, **bad})


def test_config_dict_round_trip_refuses_unknown_keys():
    cfg = ModelConfig(**TINY)
    assert ModelConfig.from_dict(cfg.to_dict()) == cfg
    with pytest.raises(ValueError, match='unknown'):
        ModelConfig.from_dict({**cfg.to_dict(), 'n_experts': 2})


@pytest.mark.parametrize('kind', ['riskmonitor', 'lpfcn'])
def test_mixup_inside_the_model_equals_mixing_the_inputs(kind):
    torch.manual_seed(0)
    cfg = ModelConfig(model=kind, dropout=0.0, **TINY)
    model = build_model(cfg).eval()
    plan, motion, mask = _inputs(b=6, a=4)
    mask[2, 1:] = False  # padded slots mix too
    plan, motion, mask = (t.clone() for t in broadcast_members(3, plan, motion, mask))
    motion = motion * torch.arange(1, 4).view(3, 1, 1, 1, 1)  # members see different inputs
    lam, perm = draw_mixup(3, 6, 1.0, torch.Generator().manual_seed(1))
    targets = torch.zeros(3, 6)
    with torch.no_grad():
        inside = model(plan, motion, mask, mixup=(lam, perm))
        outside = model(*mixup(plan, motion, mask, targets, lam, perm)[:3])
    assert torch.allclose(inside, outside, atol=1e-5)


@pytest.mark.parametrize('kind', ['riskmonitor', 'lpfcn'])
def test_shared_inputs_take_one_gemm_per_member_with_the_same_result(kind):
    torch.manual_seed(0)
    model = build_model(ModelConfig(model=kind, **TINY)).eval()
    plan, motion, mask = _inputs(b=1100, a=2)  # over SHARED_GEMM_ROWS rows at every layer
    mask[::3, 1] = False
    with torch.no_grad():
        copied = model(*(t.clone() for t in broadcast_members(3, plan, motion, mask)))
        shared = model(*broadcast_members(3, plan, motion, mask))
    assert torch.allclose(shared, copied, atol=1e-5)


def test_input_choice_reads_only_the_chosen_tokens():
    torch.manual_seed(0)
    plan, motion, mask = _inputs()
    other_plan, other_motion, _ = _inputs(seed=1)
    plan_only = build_model(ModelConfig(inputs='plan', **TINY))
    r, _ = predict_risk(plan_only, plan, motion, mask)
    assert torch.allclose(r, predict_risk(plan_only, plan, other_motion, mask)[0])
    assert not torch.allclose(r, predict_risk(plan_only, other_plan, motion, mask)[0])
    motion_only = build_model(ModelConfig(inputs='motion', **TINY))
    r, _ = predict_risk(motion_only, plan, motion, mask)
    assert torch.allclose(r, predict_risk(motion_only, other_plan, motion, mask)[0])
    assert not torch.allclose(r, predict_risk(motion_only, plan, other_motion, mask)[0])
    with pytest.raises(ValueError, match='inputs'):
        ModelConfig(inputs='bev', **TINY)
