"""Time-to-collision horizons: labels from per-step collision losses, model, training, folding."""
from pathlib import Path

import numpy as np
import pytest
import torch

from riskmonitor_ros import bag, dataset, metrics, recipe, resources, training
from riskmonitor_ros.calibration import Calibration
from riskmonitor_ros.checkpoint import load_checkpoint, save_checkpoint, weights_digest
from riskmonitor_ros.inference import FoldedRiskMonitor, inference_model
from riskmonitor_ros.model import (broadcast_members, build_model, ModelConfig, predict_all,
                                   predict_horizons, predict_risk)
from riskmonitor_ros.training import train_ensemble, TrainSettings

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


TINY = dict(d=D, n_modes=N_MODES, n_members=3, n_heads=2, ffn_dim=32, hidden_dim=16)
# The keys of a config before horizons: a model without them is recorded the same way.
CONFIG_KEYS = {'model', 'd', 'n_modes', 'n_members', 'n_layers', 'n_heads', 'ffn_dim',
               'hidden_dim', 'dropout', 'inputs'}


pytestmark = pytest.mark.usefixtures('one_torch_thread')


def _inputs(b=6, a=4, seed=0, d=D, n_modes=N_MODES):
    g = torch.Generator().manual_seed(seed)
    mask = torch.rand(b, a, generator=g) < 0.7  # some padding, some frames all padding
    return (torch.randn(b, d, generator=g), torch.randn(b, a, n_modes, d, generator=g), mask)


def _pushed(model, seed=1):
    """Return the model with weights pushed far from their initialisation, in eval mode."""
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for p in model.parameters():
            p.add_(torch.randn(p.shape, generator=g) * 0.5)
    return model.eval()


# Weights after training without horizons, recorded from the commit before them (torch
# 2.13.0+cpu, AVX2, one thread): training without horizons must stay bit for bit the same.
# Another torch build or CPU kernel may round differently; the test then skips (re-record the
# digests there from that commit).
REFERENCE_BUILD = ('2.13.0+cpu', 'AVX2')
REFERENCE_WEIGHTS = {
    ('riskmonitor', None): 'f09f2873b7d06099190da4b81d72abc9fc4ee8ac8011909fae67f58699757f1b',
    ('lpfcn', None): 'd70f42e167211500495b4a7fc362243398aa64750552c72d811a24758f73ad81',
    ('riskmonitor', 0.3): '09ac5a2bd801bee1cbba38951fb4873ebee682fc4bb6311aae31a60c889428d8',
}
# A checkpoint written before horizons (the bundled one of then, kept in test/data) and its fp32
# risks (row 0) and member risks (rows 1..E) of the bundled test bag, scored by the code of the
# commit before horizons (1ddc6a4^, AVX2; the `uniad` world's bag, rescored when it was
# bundled). Scoring has since been folded, which moves risks by float rounding (5e-7
# measured), so they are compared within a tolerance.
OLD_CHECKPOINT = (Path(__file__).resolve().parents[1] / 'data'
                  / 'riskmonitor_before_horizons.safetensors')
OLD_RISKS = OLD_CHECKPOINT.with_name('riskmonitor_before_horizons_risks.npy')
ON_REFERENCE_BUILD = pytest.mark.skipif(
    (torch.__version__, torch.backends.cpu.get_cpu_capability()) != REFERENCE_BUILD,
    reason='reference digests recorded on another torch build or CPU')


def _synthetic_dataset(frames=96, seed=0, steps=None):
    """Random tokens, one collision frame in four; per-step losses when given (F, N_T)."""
    rng = np.random.default_rng(seed)
    counts = rng.integers(0, 4, frames)
    return dataset.TokenDataset(
        plan_token=rng.normal(size=(frames, D)).astype(np.float32),
        motion_tokens=rng.normal(size=(counts.sum(), N_MODES, D)).astype(np.float32),
        offsets=np.r_[0, np.cumsum(counts)].astype(np.int64),
        collision_loss=(np.arange(frames) % 4 == 0).astype(np.float32),
        stamp_ns=np.arange(frames, dtype=np.int64) * STEP_NS,
        bag_index=np.zeros(frames, np.int32), sequence=np.arange(frames) // 16,
        collision_loss_steps=steps)


def _timed_dataset(frames, seed, first_step=None):
    """A collision in one frame of three, at a random plan step that plan token[1] tells."""
    rng = np.random.default_rng(seed + 100)
    collides = np.arange(frames) % 3 == 0
    step = rng.integers(0, 6, frames) if first_step is None else np.full(frames, first_step)
    steps = np.zeros((frames, 6), np.float32)
    steps[collides, step[collides]] = 1.0
    data = _synthetic_dataset(frames, seed, steps)
    data.collision_loss = steps.sum(axis=1)
    data.plan_token[:, 0] += 2.0 * collides
    data.plan_token[:, 1] += 1.5 * np.where(collides, step - 2.5, rng.uniform(-2.5, 2.5, frames))
    return data


def _write_bag(path, rows, with_steps=None, loss=None, seed=0):
    """Write a token bag of one frame per per-step loss row; the loss is the row's sum."""
    rng = np.random.default_rng(seed)
    custom = {bag.META_D: D, bag.META_N_MODES: N_MODES}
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


def test_a_bag_without_steps_loads_all_nan_and_refuses_horizon_labels(tmp_path):
    rows = [r for r, _ in STEP_ROWS]  # a bag as written before per-step losses: no such topic
    data = dataset.load_dataset([_write_bag(tmp_path / 'old', rows, with_steps=[0] * len(rows))])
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


def test_a_config_without_horizons_is_recorded_and_built_as_before():
    cfg = ModelConfig(**TINY)
    assert set(cfg.to_dict()) == CONFIG_KEYS
    assert ModelConfig.from_dict(cfg.to_dict()) == cfg
    assert not any('horizon' in k for k in build_model(cfg).state_dict())


def test_a_config_with_horizons_says_what_they_mean_and_round_trips():
    cfg = ModelConfig(**TINY, horizon_steps=[2, 4, 6])
    assert cfg.horizon_steps == (2, 4, 6) and cfg.horizon_s == (1.0, 2.0, 3.0)
    assert cfg.n_horizon_outputs == 2  # the whole plan's horizon is the risk itself
    data = cfg.to_dict()
    assert data['horizon_steps'] == [2, 4, 6] and data['step_s'] == 0.5
    assert data['plan_steps'] == 6
    assert ModelConfig.from_dict(data) == cfg
    assert build_model(cfg).state_dict()['horizon_out.weight'].shape == (3, 16, 2)


@pytest.mark.parametrize('values', [dict(horizon_steps=(2, 8)), dict(horizon_steps=(3, 1)),
                                    dict(horizon_steps=(0,)), dict(horizon_steps=(True,)),
                                    dict(step_s=0.0), dict(plan_steps=0)])
def test_invalid_horizons_are_refused(values):
    with pytest.raises(ValueError):
        ModelConfig(**TINY, **values)


@pytest.mark.parametrize('kind', ['riskmonitor', 'lpfcn'])
@pytest.mark.parametrize('horizons', [(2, 4, 6), (1, 3), (6,), (1, 2, 3, 4, 5, 6)])
def test_horizon_risks_are_monotone_and_at_most_the_risk(kind, horizons):
    torch.manual_seed(0)
    model = _pushed(build_model(ModelConfig(model=kind, **TINY, horizon_steps=horizons)))
    with torch.no_grad():
        logits, horizon_logits = model.forward_all(*broadcast_members(3, *_inputs()))
        assert torch.equal(model(*broadcast_members(3, *_inputs())), logits)
    assert horizon_logits.shape == (3, 6, len(horizons))
    assert (horizon_logits.diff(dim=-1) >= 0).all()
    assert (horizon_logits <= logits.unsqueeze(-1)).all()
    if horizons[-1] == 6:  # the whole plan's horizon is the risk
        assert torch.equal(horizon_logits[..., -1], logits)
    else:
        assert (horizon_logits[..., -1] < logits).all()


def test_horizons_leave_the_other_weights_and_the_risk_as_without_them():
    torch.manual_seed(0)
    plain = build_model(ModelConfig(**TINY))
    torch.manual_seed(0)
    with_horizons = build_model(ModelConfig(**TINY, horizon_steps=(2, 4, 6)))
    state = with_horizons.state_dict()
    for name, tensor in plain.state_dict().items():
        assert torch.equal(state[name], tensor), name
    x = broadcast_members(3, *_inputs())
    with torch.no_grad():
        assert torch.equal(plain.eval()(*x), with_horizons.eval()(*x))


@ON_REFERENCE_BUILD
@pytest.mark.parametrize('kind, focal_alpha', list(REFERENCE_WEIGHTS))
def test_training_without_horizons_is_bit_for_bit_as_before(kind, focal_alpha):
    data = _synthetic_dataset()
    cfg = ModelConfig(model=kind, d=D, n_modes=N_MODES, n_members=2, n_heads=2, ffn_dim=32,
                      hidden_dim=32)
    settings = TrainSettings(epochs=2, batch_size=16, precision='fp32', seed=3,
                             focal_alpha=focal_alpha)
    model, _ = train_ensemble(data, np.arange(len(data)), cfg, settings, progress=False)
    assert weights_digest(model.state_dict()) == REFERENCE_WEIGHTS[kind, focal_alpha]


def test_a_tiny_model_learns_when_the_collision_comes():
    train, test = _timed_dataset(384, 0), _timed_dataset(192, 1)
    cfg = ModelConfig(d=D, n_modes=N_MODES, n_members=2, n_heads=2, ffn_dim=32, hidden_dim=32,
                      horizon_steps=(2, 4, 6))
    model, log = train_ensemble(train, np.arange(len(train)), cfg,
                                TrainSettings(epochs=12, batch_size=32, precision='fp32'),
                                progress=False)
    assert np.shape(log['horizon_focal_alpha']) == (2, 3)
    risks, members = training.score_horizons(model, test)  # folded, uncalibrated
    assert risks.shape == (len(test), 3) and members.shape == (2, len(test), 3)
    labels = dataset.horizon_labels(test, cfg.horizon_steps)
    collides = test.labels
    for j in range(2):
        assert metrics.auroc(labels[:, j], risks[:, j]) > 0.8
        # Among collision frames, only the horizon outputs can tell early from late ones.
        assert metrics.auroc(labels[collides, j], risks[collides, j]) > 0.65


def test_horizon_alpha_is_the_subsets_rule_per_horizon():
    targets = np.array([[1, 1], [0, 1], [0, 1], [0, 0], [0, 0], [0, 0]], np.float32)
    subsets = [np.array([0, 1, 2, 3]), np.array([0, 1, 2, 4, 5])]
    alphas = training.horizon_focal_alpha(targets, subsets, (2, 6))
    np.testing.assert_allclose(alphas, [[3 / 4, 1 / 4], [4 / 5, 2 / 5]])
    assert training.horizon_focal_alpha(targets, subsets, (2, 6), 0.3) == [[0.3, 0.3]] * 2
    targets[:, 0] = 0  # no collision within 2 steps
    with pytest.raises(ValueError, match='within 2 plan steps'):
        training.horizon_focal_alpha(targets, subsets, (2, 6))


def test_mixup_mixes_the_horizon_targets_with_the_labels(monkeypatch):
    # Every collision at the first step: each horizon's labels are the risk's labels, so mixed
    # with the same lambda and partners, each horizon's targets are the risk's targets.
    data = _timed_dataset(96, 0, first_step=0)
    calls = []

    def recording_focal_loss(logits, targets, alpha, gamma):
        calls.append(targets)
        return focal_loss(logits, targets, alpha, gamma)

    focal_loss = training.focal_loss
    monkeypatch.setattr(training, 'focal_loss', recording_focal_loss)
    cfg = ModelConfig(**TINY, horizon_steps=(1, 3, 6))
    train_ensemble(data, np.arange(len(data)), cfg,
                   TrainSettings(epochs=1, batch_size=16, precision='fp32'), progress=False)
    assert len(calls) % 2 == 0 and len(calls) >= 4
    for label, horizons in zip(calls[::2], calls[1::2]):
        assert horizons.shape == (*label.shape, 2)
        assert ((label > 0) & (label < 1)).any()  # mixed
        assert torch.equal(horizons, label.unsqueeze(-1).expand_as(horizons))


@pytest.mark.parametrize('settings, match', [
    (TrainSettings(epochs=1, objective='regression'), 'classification objective'),
    (TrainSettings(epochs=1), 'collision_loss_steps'),
])
def test_horizons_refuse_what_they_cannot_train(settings, match):
    data = _synthetic_dataset(48)  # no per-step losses
    cfg = ModelConfig(**TINY, horizon_steps=(2, 6))
    with pytest.raises(ValueError, match=match):
        train_ensemble(data, np.arange(len(data)), cfg, settings, progress=False)


def test_an_old_checkpoint_scores_as_before():
    model, record = load_checkpoint(OLD_CHECKPOINT)
    assert not record.config.horizon_steps and record.calibration.horizon_shift is None
    data = dataset.load_dataset([resources.sample_bags()[0]])
    risks, members = training.score_dataset(model, data)
    before = np.load(OLD_RISKS)
    assert before.shape == (1 + model.cfg.n_members, len(data))
    np.testing.assert_allclose(risks, before[0], rtol=0, atol=1e-5)
    np.testing.assert_allclose(members, before[1:], rtol=0, atol=1e-5)


def test_an_old_checkpoint_loads_with_no_horizons(tmp_path):
    model, record = load_checkpoint(OLD_CHECKPOINT)
    assert 'horizon_steps' not in record.config.to_dict()
    assert 'horizon_shift' not in record.calibration.to_dict()
    folded = inference_model(model, 'fp32')
    frames = _inputs(a=5, d=model.cfg.d, n_modes=model.cfg.n_modes)
    risk, members = predict_risk(folded, *frames)
    prediction = predict_all(folded, *frames)
    assert torch.equal(prediction.risk, risk) and torch.equal(prediction.member_risk, members)
    assert prediction.horizon_risk.shape == (6, 0)
    assert prediction.member_horizon_risk.shape == (model.cfg.n_members, 6, 0)
    # Saved again, it is recorded as before horizons.
    save_checkpoint(tmp_path / 'again.safetensors', model, record.threshold, record.info)
    again, again_record = load_checkpoint(tmp_path / 'again.safetensors')
    assert again_record.config == record.config
    assert torch.equal(predict_risk(inference_model(again, 'fp32'), *frames)[0], risk)


@pytest.mark.parametrize('inputs', ['plan+motion', 'plan', 'motion'])
@pytest.mark.parametrize('n_layers', [1, 2])
@pytest.mark.parametrize('horizons', [(2, 4, 6), (1, 3)])
def test_folded_horizons_equal_the_trained_model(inputs, n_layers, horizons):
    torch.manual_seed(0)
    cfg = ModelConfig(**TINY, inputs=inputs, n_layers=n_layers, horizon_steps=horizons)
    model = _pushed(build_model(cfg))
    folded = inference_model(model, 'fp32')
    assert isinstance(folded, FoldedRiskMonitor)
    for a in (0, 1, 4):
        frames = _inputs(a=a)
        want, got = predict_all(model, *frames), predict_all(folded, *frames)
        for name in want._fields:
            torch.testing.assert_close(getattr(got, name), getattr(want, name), atol=1e-5,
                                       rtol=0)
        assert torch.equal(predict_horizons(folded, *frames)[0], got.horizon_risk)
    assert want.member_horizon_risk.std() > 0.05  # spread risks: a real comparison
    # bf16 weights carry the horizons too.
    plan, motion, mask = frames
    bf16 = predict_all(inference_model(model, 'bf16'), plan.bfloat16(), motion.bfloat16(), mask)
    torch.testing.assert_close(bf16.horizon_risk, want.horizon_risk, atol=3e-2, rtol=0)


def _calibrated(horizons=(2, 4, 6), kind='isotonic', horizon_shift=None):
    torch.manual_seed(0)
    model = _pushed(build_model(ModelConfig(**TINY, horizon_steps=horizons)))
    params = {'isotonic': {'x': [0.05, 0.3, 0.6, 0.95], 'y': [0.01, 0.1, 0.2, 0.7]},
              'temperature': {'a': 0.5, 'b': 0.0}, 'identity': {}}[kind]
    shift = [-1.0, -1.5, -2.0]
    if horizon_shift is None:
        horizon_shift = [[s - 1.0, s - 0.5, s][-len(horizons):] for s in shift]
    model.calibration = Calibration(shift, kind, params, horizon_shift=horizon_shift)
    return model


@pytest.mark.parametrize('kind', ['isotonic', 'temperature', 'identity'])
def test_calibrated_horizons_follow_the_risk_and_stay_monotone(kind):
    model = _calibrated(kind=kind)
    frames = _inputs(b=32, a=3)
    p = predict_all(inference_model(model, 'fp32'), *frames)
    torch.testing.assert_close(p.risk, predict_risk(model, *frames)[0], atol=1e-6, rtol=0)
    for horizon, risk in ((p.horizon_risk, p.risk), (p.member_horizon_risk, p.member_risk)):
        assert (horizon.diff(dim=-1) >= 0).all() and (horizon <= risk.unsqueeze(-1)).all()
        # The whole plan's horizon is the calibrated risk.
        torch.testing.assert_close(horizon[..., -1], risk, atol=1e-6, rtol=0)
    if kind == 'identity':  # no map: each horizon is its prior-shifted logit's risk
        logits = model.forward_all(*broadcast_members(3, *frames))[1]
        shift = torch.tensor(model.calibration.horizon_shift).unsqueeze(1)
        torch.testing.assert_close(p.member_horizon_risk, torch.sigmoid(logits + shift),
                                   atol=1e-6, rtol=0)


def test_calibrated_horizons_stay_monotone_when_shifts_are_out_of_order():
    # A fixed focal alpha can give a shorter horizon a larger shift than a longer one.
    model = _calibrated(horizons=(1, 2, 3), kind='identity',
                        horizon_shift=[[4.0, 0.0, -3.0]] * 3)
    p = predict_all(model, *_inputs(b=32))
    assert (p.member_horizon_risk.diff(dim=-1) >= 0).all()
    assert (p.member_horizon_risk <= p.member_risk.unsqueeze(-1)).all()


def test_a_calibration_without_horizon_shifts_refuses_horizons():
    model = _calibrated()
    model.calibration = Calibration([0.0] * 3)
    with pytest.raises(ValueError, match='no horizon shifts'):
        predict_all(model, *_inputs())
    assert predict_risk(model, *_inputs())[0].shape == (6,)  # the risk alone still works
    model.calibration = Calibration([0.0] * 3, horizon_shift=[[0.0, 0.0]] * 3)
    with pytest.raises(ValueError, match='3 x 2 members x horizons, the model 3 x 3'):
        predict_all(model, *_inputs())


def test_a_checkpoint_with_horizons_round_trips(tmp_path):
    model = _calibrated()
    info = {'calibration': model.calibration.to_dict()}
    save_checkpoint(tmp_path / 'h.safetensors', model, 0.3, info)
    loaded, record = load_checkpoint(tmp_path / 'h.safetensors')
    assert record.config.horizon_steps == (2, 4, 6) and record.config.horizon_s[-1] == 3.0
    frames = _inputs()
    want, got = predict_all(model, *frames), predict_all(inference_model(loaded, 'fp32'), *frames)
    torch.testing.assert_close(got.horizon_risk, want.horizon_risk, atol=1e-5, rtol=0)


def _recipe(**values):
    return recipe.Recipe(ensemble=2, widths={'n_heads': 2, 'ffn_dim': 32, 'hidden_dim': 32},
                         **values)


def test_the_recipe_trains_horizons_when_the_frames_have_steps(tmp_path):
    data = _timed_dataset(480, 0)
    logs = []
    settings = TrainSettings(epochs=8, batch_size=32, precision='fp32')
    fitted, (train_idx, val_idx) = recipe.train_checkpoint(
        data, tmp_path / 'h.safetensors', _recipe(settings=settings), progress=False,
        log=logs.append)
    assert 'time-to-collision horizons: 1 s, 2 s, 3 s (2, 4, 6 of 6 plan steps)' in logs
    model, record = load_checkpoint(tmp_path / 'h.safetensors')
    assert record.config.horizon_steps == (2, 4, 6) and record.config.step_s == 0.5
    horizons = record.info['validation']['horizons']
    assert [(h['steps'], h['seconds']) for h in horizons] == [(2, 1.0), (4, 2.0), (6, 3.0)]
    assert all(h['auroc'] > 0.75 for h in horizons)
    assert horizons[-1]['auroc'] == pytest.approx(record.info['validation']['auroc'], abs=1e-3)
    # Each horizon's own prior shift; the whole plan's is the risk's.
    shift = np.asarray(record.calibration.horizon_shift)
    assert shift.shape == (2, 3)
    np.testing.assert_allclose(shift[:, -1], record.calibration.member_shift)
    assert (np.diff(shift, axis=1) > 0).all()  # automatic alpha: logit of each one's share
    p = predict_all(inference_model(model, 'fp32'), *data.batch(val_idx)[:3])
    assert (p.horizon_risk.diff(dim=-1) >= 0).all()
    torch.testing.assert_close(p.horizon_risk[:, -1], p.risk, atol=1e-6, rtol=0)


def test_the_recipe_trains_no_horizons_without_steps():
    data = _synthetic_dataset(96)
    logs = []
    settings = TrainSettings(epochs=1, batch_size=32, precision='fp32')
    fitted = recipe.fit(data, np.arange(64), data, np.arange(64, 96), _recipe(settings=settings),
                        progress=False, log=logs.append)
    assert logs[0] == ('no time-to-collision horizons: 64 of 64 training frames have no '
                       'per-step collision loss (/planner/collision_loss_steps)')
    assert fitted.model.cfg.horizon_steps == () and 'horizons' not in fitted.validation
    assert fitted.model.calibration.horizon_shift is None
    with pytest.raises(recipe.RecipeError, match='64 of 64 training frames lack'):
        recipe.fit(data, np.arange(64), data, np.arange(64, 96),
                   _recipe(settings=settings, horizon_steps=(2, 6)), progress=False,
                   log=logs.append)


def test_asked_for_horizons_need_a_collision_within_each():
    data = _timed_dataset(96, 0, first_step=3)  # every collision in the fourth step
    with pytest.raises(recipe.RecipeError, match='within 2 plan steps'):
        recipe.with_horizons(_recipe(horizon_steps=(2, 6)), data, np.arange(96))
    logs = []
    steps = recipe.with_horizons(_recipe(), data, np.arange(96), logs.append).horizon_steps
    assert steps == (4, 6) and logs[-1].startswith('  left out: 2 steps')
