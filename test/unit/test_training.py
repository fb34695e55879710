"""Ensemble training on tokens stored in either dtype."""
import numpy as np
import pytest
import torch

from riskmonitor_ros.dataset import TokenDataset
from riskmonitor_ros.model import ModelConfig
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


def test_scoring_a_model_folded_once_equals_folding_it_at_every_call(monkeypatch):
    from riskmonitor_ros import training
    from riskmonitor_ros.inference import inference_model

    cfg = ModelConfig(d=D, n_modes=N_MODES, n_members=2, n_heads=2, ffn_dim=32, hidden_dim=16)
    data = _dataset(False)
    model, _ = train_ensemble(data, np.arange(len(data)), cfg,
                              TrainSettings(epochs=1, batch_size=8, precision='fp32'))
    folded = inference_model(model, 'fp32')
    assert type(folded) is not type(model)
    risk, members = score_dataset(model, data)

    def no_second_fold(*args):
        raise AssertionError('a prepared model was folded again')

    monkeypatch.setattr(training, 'inference_model', no_second_fold)
    risk_prepared, members_prepared = training.score_folded(folded, data)
    np.testing.assert_array_equal(risk, risk_prepared)
    np.testing.assert_array_equal(members, members_prepared)
