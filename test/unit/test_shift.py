"""The shift score: about 1 % of fresh in-distribution frames warn, shifted frames do."""
import numpy as np
import pytest

from riskmonitor_ros import checkpoint, shift, synthetic
from riskmonitor_ros.dataset import load_dataset
from riskmonitor_ros.model import build_model, ModelConfig


def _features(n, rng, offset=0.0):
    basis = np.random.default_rng(42).normal(size=(6, 40))
    return rng.normal(size=(n, 6)) @ basis + rng.normal(0, 0.1, (n, 40)) + offset


def test_warning_rate_on_fresh_and_shifted_frames():
    rng = np.random.default_rng(0)
    model = shift.fit_shift(_features(3000, rng), _features(1000, rng))
    fresh = model.score(_features(5000, rng)) > model.threshold
    assert 0.002 < fresh.mean() < 0.03
    assert np.median(model.score(_features(2000, rng))) == pytest.approx(1.0, abs=0.35)
    shifted = model.score(_features(2000, rng, offset=1.0)) > model.threshold
    assert shifted.mean() > 0.95


def test_score_frame_equals_the_dataset_features(tmp_path):
    synthetic.write_bag(tmp_path / 'b', synthetic.SyntheticSpec(d=16, n_modes=2, sequences=5,
                                                                frames_per_sequence=4))
    data = load_dataset([tmp_path / 'b'])
    features = shift.frame_features(data)
    model = shift.fit_shift(features)
    for i in range(len(data)):
        motion = data.motion_tokens[data.offsets[i]:data.offsets[i + 1]]
        assert model.score_frame(data.plan_token[i], motion) == pytest.approx(
            float(model.score(features[i])), rel=1e-5)
    assert model.score_frame(data.plan_token[0], np.zeros((0, 2, 16))) > 0  # no agents


def test_the_statistics_round_trip_through_a_checkpoint(tmp_path):
    rng = np.random.default_rng(3)
    stats = shift.fit_shift(_features(500, rng)[:, :16])
    cfg = ModelConfig(model='lpfcn', d=8, n_modes=2, n_members=2, hidden_dim=4)
    path = tmp_path / 'shift.safetensors'
    checkpoint.save_checkpoint(path, build_model(cfg), 0.5, shift=stats)
    _, record = checkpoint.load_checkpoint(path)
    probe = _features(50, rng)[:, :16]
    assert record.shift.score(probe) == pytest.approx(stats.score(probe), rel=1e-4)
    assert record.shift.threshold == stats.threshold
