"""The training recipe writes a checkpoint with calibration, every threshold mode and the shift
statistics, and its calibrated risks are better calibrated on fresh frames than the raw ones."""
import numpy as np
import pytest

from riskmonitor_ros import checkpoint, dataset, metrics, recipe, synthetic, thresholds, training


@pytest.fixture(scope='module')
def trained(tmp_path_factory):
    root = tmp_path_factory.mktemp('recipe')
    spec = dict(d=8, n_modes=2, frames_per_sequence=6, max_agents=3)
    synthetic.write_bag(root / 'train', synthetic.SyntheticSpec(sequences=100, seed=1, **spec))
    synthetic.write_bag(root / 'test', synthetic.SyntheticSpec(sequences=60, seed=2, **spec))
    data = dataset.load_dataset([root / 'train'])
    r = recipe.Recipe(settings=training.TrainSettings(epochs=3, seed=0, precision='fp32'),
                      widths={'n_heads': 2, 'ffn_dim': 16, 'hidden_dim': 16})
    fitted, split = recipe.train_checkpoint(data, root / 'ck.safetensors', r, progress=False,
                                            log=lambda _: None)
    return root, data, fitted, split


def test_the_checkpoint_records_calibration_thresholds_and_shift(trained):
    root, data, fitted, (train_idx, val_idx) = trained
    model, record = checkpoint.load_checkpoint(root / 'ck.safetensors')
    assert record.calibration == fitted.model.calibration
    assert record.calibration.kind in ('identity', 'temperature', 'platt', 'isotonic')
    stored = record.info['thresholds']
    labels = data.labels[val_idx]
    assert len(stored['positive_risks']) == labels.sum()
    assert len(stored['negative_risks']) == (~labels).sum()
    assert record.threshold == pytest.approx(stored['max_f1'])
    for mode in ('max_f1', 'false_alarm'):
        assert 0.0 <= thresholds.checkpoint_threshold(record, mode) <= 1.0
    if labels.sum() >= 9:  # what the miss mode needs at its default budget of 10 %
        assert 0.0 <= thresholds.checkpoint_threshold(record, 'miss') <= 1.0
    else:
        with pytest.raises(thresholds.ThresholdError, match='needs at least 9'):
            thresholds.checkpoint_threshold(record, 'miss')
    assert record.shift is not None and record.shift.threshold > 0
    assert 'uncalibrated' in record.info['validation']


def test_calibrated_risks_are_better_calibrated_on_fresh_frames(trained):
    root, *_ = trained
    model, record = checkpoint.load_checkpoint(root / 'ck.safetensors')
    test = dataset.load_dataset([root / 'test'])
    calibrated, _ = training.score_dataset(model, test)
    model.calibration = None
    raw, _ = training.score_dataset(model, test)
    ece_raw = metrics.expected_calibration_error(test.labels, raw)
    ece_cal = metrics.expected_calibration_error(test.labels, calibrated)
    assert ece_cal < ece_raw / 2
    # Members are shifted before they are averaged, so the order can move a little, not worsen.
    assert metrics.auroc(test.labels, calibrated) >= metrics.auroc(test.labels, raw) - 0.02
    assert np.all((calibrated >= 0) & (calibrated <= 1))
