"""Calibration: the prior shift by hand, a known miscalibration undone, the maps in torch and
numpy alike, PAV against scikit-learn, and the checkpoint round trip."""
import numpy as np
import pytest
from sklearn.isotonic import IsotonicRegression
from sklearn.metrics import roc_auc_score
import torch

from riskmonitor_ros import calibration, checkpoint, metrics
from riskmonitor_ros.calibration import Calibration, fit_calibration, logit, prior_shift, sigmoid
from riskmonitor_ros.model import build_model, ModelConfig, predict_risk


def test_prior_shift_of_balanced_subsets_is_the_true_prior_log_odds():
    # 100 positives, 900 negatives, 4 members: each subset holds the 100 positives and 225
    # negatives, and the auto focal weight alpha = 225 / 325 balances it fully.
    shifts = prior_shift(100, 900, [325] * 4, [225 / 325] * 4)
    assert shifts == pytest.approx([np.log(100 / 900)] * 4)
    # Without the focal weight (alpha 0.5) only the undersampling is undone.
    expected = np.log(1 / 9) - np.log(100 / 225)
    assert prior_shift(100, 900, [325], [0.5]) == pytest.approx([expected])


def _miscalibrated(n, rng):
    """Labels drawn from true probabilities and overconfident, shifted raw member risks."""
    truth = rng.beta(0.7, 4.0, n)
    labels = rng.random(n) < truth
    raw = sigmoid(2.5 * logit(truth) + 3.0)  # too confident and too high
    members = np.stack([sigmoid(logit(raw) + rng.normal(0, 0.05, n)) for _ in range(3)])
    return labels, members


def test_a_known_miscalibration_is_undone_on_fresh_frames():
    rng = np.random.default_rng(0)
    labels, members = _miscalibrated(4000, rng)
    cal = fit_calibration(members, labels, [0.0, 0.0, 0.0], seed=0)
    assert cal.kind in ('platt', 'isotonic')  # identity and temperature cannot undo a shift
    assert cal.selection[cal.kind] < cal.selection['identity']
    fresh_labels, fresh = _miscalibrated(20000, rng)
    raw = fresh.mean(axis=0)
    calibrated = cal.apply(torch.as_tensor(logit(fresh), dtype=torch.float32))[0].numpy()
    assert metrics.expected_calibration_error(fresh_labels, raw) > 0.10
    assert metrics.expected_calibration_error(fresh_labels, calibrated) < 0.02
    assert metrics.expected_calibration_error(fresh_labels, calibrated, n_bins=15) < 0.025
    assert roc_auc_score(fresh_labels, calibrated) == pytest.approx(
        roc_auc_score(fresh_labels, raw), abs=2e-3)


@pytest.mark.parametrize('kind', calibration.MAPS)
def test_the_torch_map_equals_the_numpy_map(kind):
    rng = np.random.default_rng(1)
    p = rng.random(500)
    labels = rng.random(500) < p ** 2
    cal = Calibration([0.3, -0.2], kind, calibration.fit_map(kind, p, labels))
    member_logits = torch.as_tensor(rng.normal(0, 2, (2, 300)), dtype=torch.float32)
    risk, members = cal.apply(member_logits)
    shifted = sigmoid(member_logits.double().numpy() + np.array([[0.3], [-0.2]]))
    assert risk.numpy() == pytest.approx(cal.map_numpy(shifted.mean(axis=0)), abs=2e-6)
    assert members.numpy() == pytest.approx(cal.map_numpy(shifted), abs=2e-6)


def test_isotonic_pools_like_scikit_learn_and_keeps_the_order():
    rng = np.random.default_rng(2)
    x = rng.random(300)
    y = (rng.random(300) < x).astype(float)
    knots_x, knots_y = calibration.isotonic(x, y)
    expected = np.unique(IsotonicRegression().fit_transform(x, y))
    assert np.sort(np.unique(np.round(knots_y, 12))) == pytest.approx(expected, abs=1e-12)
    assert np.all(np.diff(knots_x) > 0) and np.all(np.diff(knots_y) > 0)
    inside = np.sort(rng.uniform(knots_x[0], knots_x[-1], 100))
    assert np.all(np.diff(np.interp(inside, knots_x, knots_y)) > 0)  # strictly increasing


def test_without_both_classes_the_map_is_the_identity():
    cal = fit_calibration(np.full((2, 10), 0.3), np.zeros(10, bool), [0.1, 0.1])
    assert cal.kind == 'identity' and cal.member_shift == [0.1, 0.1]


def test_a_checkpoint_carries_its_calibration_into_predict_risk(tmp_path):
    cfg = ModelConfig(d=8, n_modes=2, n_members=2, n_heads=2, ffn_dim=8, hidden_dim=8)
    torch.manual_seed(0)
    model = build_model(cfg).eval()
    cal = Calibration([-1.0, -1.5], 'platt', {'a': 0.7, 'b': -0.2})
    path = tmp_path / 'cal.safetensors'
    checkpoint.save_checkpoint(path, model, 0.4, {'calibration': cal.to_dict()})
    loaded, record = checkpoint.load_checkpoint(path)
    assert record.calibration == cal
    plan, motion = torch.randn(5, 8), torch.randn(5, 3, 2, 8)
    mask = torch.ones(5, 3, dtype=torch.bool)
    raw_risk, raw_members = predict_risk(model, plan, motion, mask)
    risk, members = predict_risk(loaded, plan, motion, mask)
    shifted = sigmoid(logit(raw_members.double().numpy()) + np.array([[-1.0], [-1.5]]))
    assert risk.numpy() == pytest.approx(cal.map_numpy(shifted.mean(axis=0)), abs=1e-5)
    assert members.numpy() == pytest.approx(cal.map_numpy(shifted), abs=1e-5)


def test_a_checkpoint_without_calibration_loads_uncalibrated(tmp_path):
    cfg = ModelConfig(model='lpfcn', d=8, n_modes=2, n_members=2, hidden_dim=4)
    path = tmp_path / 'old.safetensors'
    checkpoint.save_checkpoint(path, build_model(cfg), 0.5)
    model, record = checkpoint.load_checkpoint(path)
    assert record.calibration is None and model.calibration is None


def test_a_malformed_calibration_is_refused_naming_the_file(tmp_path):
    cfg = ModelConfig(model='lpfcn', d=8, n_modes=2, n_members=2, hidden_dim=4)
    path = tmp_path / 'bad.safetensors'
    checkpoint.save_checkpoint(path, build_model(cfg), 0.5,
                               {'calibration': {'member_shift': [0.0], 'kind': 'magic'}})
    with pytest.raises(checkpoint.CheckpointError, match='bad.safetensors'):
        checkpoint.load_checkpoint(path)
