"""Ensemble training on tokens stored in either dtype."""
import numpy as np
import pytest
import torch

from riskmonitor_ros.dataset import TokenDataset
from riskmonitor_ros.model import ModelConfig, predict_risk
from riskmonitor_ros.training import score_dataset, train_ensemble, TrainSettings

D, N_MODES = 16, 2


def _dataset(bf16_bits, frames=64, seed=0):
    """Random tokens, rounded to bf16; stored as bf16 bits (int16) or as float32."""
    rng = np.random.default_rng(seed)
    counts = rng.integers(0, 4, frames)
    motion = torch.from_numpy(rng.normal(size=(counts.sum(), N_MODES, D)).astype(np.float32))
    motion = motion.to(torch.bfloat16)
    motion = motion.view(torch.int16).numpy() if bf16_bits else motion.float().numpy()
    return TokenDataset(
        plan_token=rng.normal(size=(frames, D)).astype(np.float32),
        motion_tokens=motion,
        offsets=np.r_[0, np.cumsum(counts)].astype(np.int64),
        collision_loss=(np.arange(frames) % 4 == 0).astype(np.float32),
        stamp_ns=np.arange(frames, dtype=np.int64) * 500_000_000,
        bag_index=np.zeros(frames, np.int32),
        sequence=np.arange(frames) // 16)


@pytest.mark.parametrize('precision', ['fp32', 'bf16'])
def test_bf16_stored_tokens_train_like_their_float32_values(precision):
    # The paper bench loads tokens as bf16 to halve memory; training at fp32 (auto on a CPU
    # without native bf16) must widen them, and then learns exactly what float32 storage of the
    # same values teaches.
    cfg = ModelConfig(d=D, n_modes=N_MODES, n_members=2, n_heads=2, ffn_dim=32, hidden_dim=16)
    settings = TrainSettings(epochs=2, batch_size=8, precision=precision)
    risks = []
    for bits in (True, False):
        data = _dataset(bits)
        model, log = train_ensemble(data, np.arange(len(data)), cfg, settings)
        assert log['precision'] == precision and np.isfinite(log['epochs'][-1]['loss'])
        risks.append(score_dataset(model, data)[0])
    assert risks[0].shape == (64,) and np.isfinite(risks[0]).all()
    np.testing.assert_allclose(risks[0], risks[1], atol=1e-6)


def _frame_by_frame(model, data, index):
    """Return (risk (F,), member risks (E, F)) of the trained module, one unpadded frame a call."""
    risks, members = [], []
    for i in index:
        plan = torch.from_numpy(data.plan_token[i:i + 1])  # (1, d)
        motion = torch.from_numpy(data.motion_tokens[data.offsets[i]:data.offsets[i + 1]])
        motion = motion[None]  # (1, N_a, N_m, d)
        risk, member = predict_risk(model, plan, motion,
                                    torch.ones(motion.shape[:2], dtype=torch.bool))
        risks.append(float(risk[0]))
        members.append(member[:, 0].numpy())
    return np.array(risks), np.array(members).T


def test_scoring_is_the_trained_model_frame_by_frame_folded_once(monkeypatch):
    from riskmonitor_ros import training
    from riskmonitor_ros.inference import inference_model

    cfg = ModelConfig(d=D, n_modes=N_MODES, n_members=2, n_heads=2, ffn_dim=32, hidden_dim=16)
    data = _dataset(False)
    model, _ = train_ensemble(data, np.arange(len(data)), cfg,
                              TrainSettings(epochs=1, batch_size=8, precision='fp32'))
    index = np.arange(3, len(data), 2)  # a subset, in batches of 8 padded to their agent counts
    assert 0 in data.n_agents()[index] and 3 in data.n_agents()[index]
    want, want_members = _frame_by_frame(model, data, index)
    assert np.ptp(want) > 1e-3 and np.ptp(want_members[0] - want_members[1]) > 1e-3
    # Folding and padding change the arithmetic only by float rounding (docs/design.md: 1e-6)
    risk, members = score_dataset(model, data, index, batch_size=8)
    np.testing.assert_allclose(risk, want, rtol=0, atol=1e-6)
    np.testing.assert_allclose(members, want_members, rtol=0, atol=1e-6)

    folded = inference_model(model, 'fp32')
    assert type(folded) is not type(model)

    def no_second_fold(*args):
        raise AssertionError('a prepared model was folded again')

    monkeypatch.setattr(training, 'inference_model', no_second_fold)
    risk, members = training.score_folded(folded, data, index, batch_size=8)
    np.testing.assert_allclose(risk, want, rtol=0, atol=1e-6)
    np.testing.assert_allclose(members, want_members, rtol=0, atol=1e-6)
