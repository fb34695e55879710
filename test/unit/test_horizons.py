"""Time-to-collision horizons: labels from per-step collision losses, model, training, folding."""
import numpy as np
import pytest

from riskmonitor_ros import bag, dataset, resources

D, N_MODES = 16, 2
STEP_NS = 500_000_000
# Per-step losses (N_T = 6) and their labels within 2, 4 and 6 steps, computed by hand.
STEP_ROWS = [
    ([0, 0, 0, 0, 0, 0], [False, False, False]),
    ([0, 0, 0.5, 0, 0, 0], [False, True, True]),
    ([0.25, 0, 0, 0, 0, 1], [True, True, True]),
    ([0, 0, 0, 0, 0, 0.75], [False, False, True]),
    ([0, 1e-3, 0, 0, 0, 0], [True, True, True]),
    ([0, 0, 0, 2, 0, 0], [False, True, True]),
]


def _write_bag(path, rows, with_steps=None, loss=None, seed=0):
    """Write a token bag of one frame per per-step loss row; the loss is the row's sum."""
    rng = np.random.default_rng(seed)
    custom = {dataset.META_D: D, dataset.META_N_MODES: N_MODES}
    with bag.BagWriter(path, custom) as writer:
        for i, row in enumerate(rows):
            row = np.asarray(row, np.float32).reshape(1, -1)
            tensors = {
                bag.PLAN_TOKEN_TOPIC: rng.normal(size=(1, D)),
                bag.MOTION_TOKENS_TOPIC: rng.normal(size=(2 * N_MODES, D)),
                bag.COLLISION_LOSS_TOPIC: np.array([[row.sum() if loss is None else loss[i]]]),
            }
            if with_steps is None or with_steps[i]:
                tensors[bag.COLLISION_LOSS_STEPS_TOPIC] = row
            writer.write_frame(i * STEP_NS, tensors)
    return path


def test_horizon_labels_match_hand_computed_steps(tmp_path):
    rows, expected = zip(*STEP_ROWS)
    data = dataset.load_dataset([_write_bag(tmp_path / 'steps', rows)])
    assert data.collision_loss_steps.dtype == np.float32
    np.testing.assert_array_equal(data.collision_loss_steps, np.asarray(rows, np.float32))
    assert data.has_loss_steps.all()
    np.testing.assert_array_equal(dataset.horizon_labels(data, (2, 4, 6)), expected)
    # The whole plan's horizon is the frame's label; one step is the first step's loss.
    np.testing.assert_array_equal(dataset.horizon_labels(data, (6,))[:, 0], data.labels)
    np.testing.assert_array_equal(dataset.horizon_labels(data, (1,))[:, 0],
                                  [r[0] > 0 for r in rows])
    sub = data.subset([3, 1])
    np.testing.assert_array_equal(sub.collision_loss_steps, np.asarray(rows, np.float32)[[3, 1]])


def test_a_bag_without_steps_loads_all_nan_and_refuses_horizon_labels():
    data = dataset.load_dataset([resources.sample_bags()[0]])
    assert data.collision_loss_steps.shape == (len(data), 0)
    assert not data.has_loss_steps.any()
    with pytest.raises(ValueError, match='collision_loss_steps.*every frame'):
        dataset.horizon_labels(data, (2, 4, 6))


def test_frames_without_steps_get_nan_rows(tmp_path):
    rows = [r for r, _ in STEP_ROWS]
    # Steps on some frames only (read in a second pass), and a bag without the topic.
    some = _write_bag(tmp_path / 'some', rows, with_steps=[1, 0, 1, 1, 0, 1])
    none = _write_bag(tmp_path / 'none', rows, with_steps=[0] * len(rows))
    data = dataset.load_dataset([some, none])
    assert data.collision_loss_steps.shape == (2 * len(rows), 6)
    np.testing.assert_array_equal(data.has_loss_steps, [1, 0, 1, 1, 0, 1] + [0] * len(rows))
    np.testing.assert_array_equal(data.collision_loss_steps[2], rows[2])
    assert np.isnan(data.collision_loss_steps[~data.has_loss_steps]).all()
    labels = dataset.horizon_labels(data, (2, 6), index=[0, 2, 3])
    np.testing.assert_array_equal(labels, [[False, False], [True, True], [False, True]])
    with pytest.raises(ValueError, match='4 of 12 frames'):
        dataset.horizon_labels(dataset.load_dataset([some, some]), (2,))


@pytest.mark.parametrize('rows, loss, match', [
    ([[0, -0.5, 0, 0, 0, 1]], [0.5], 'negative'),
    ([[0, 0.5, 0, 0, 0, 1]], [1.0], 'sum to 1.5'),
    ([[0, 0, 0, 0, 0, 1e-7]], [0.0], 'sum to 1.*e-07, but'),  # within tolerance, but labels differ
    ([[0, 0, 0, 0, 0, 0], [0, 0, 0, 0, 1]], None, 'expected 1 x 6'),
])
def test_invalid_steps_are_one_bag_error(tmp_path, rows, loss, match):
    path = _write_bag(tmp_path / 'bad', rows, loss=loss)
    with pytest.raises(bag.BagError, match=match) as err:
        dataset.load_dataset([path])
    assert str(path) in str(err.value) and bag.COLLISION_LOSS_STEPS_TOPIC in str(err.value)


@pytest.mark.parametrize('horizons', [(0, 2), (2, 2), (4, 2), (2.0,), (7,)])
def test_horizon_steps_are_checked(tmp_path, horizons):
    data = dataset.load_dataset([_write_bag(tmp_path / 'steps', [r for r, _ in STEP_ROWS])])
    with pytest.raises(ValueError, match='horizon'):
        dataset.horizon_labels(data, horizons)
