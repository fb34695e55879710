"""The regression objective (the paper's classification-vs-regression ablation): the same ensemble
trained with L2 on log(1 + collision loss), scored by its prediction, never saved for the node."""
import numpy as np
import pytest
import torch

from riskmonitor_ros import recipe, training
from riskmonitor_ros.dataset import TokenDataset
from riskmonitor_ros.model import build_model, ModelConfig

D, N_MODES = 16, 2
CFG = ModelConfig(d=D, n_modes=N_MODES, n_members=2, n_heads=2, ffn_dim=32, hidden_dim=32)


def _planted(frames, seed, weight_seed=7):
    """Random tokens whose collision loss grows with a plan term plus the nearest agent's term.

    About a quarter of the frames collide, with losses up to about 5; the fixed weights make
    every seed one "planner", so frames of another seed are held out from the same task.
    """
    w = np.random.default_rng(weight_seed).normal(size=(2, D)) / np.sqrt(D)
    rng = np.random.default_rng(seed)
    counts = rng.integers(0, 4, frames)
    plan = rng.normal(size=(frames, D)).astype(np.float32)
    motion = rng.normal(size=(counts.sum(), N_MODES, D)).astype(np.float32)
    offsets = np.r_[0, np.cumsum(counts)].astype(np.int64)
    agent = motion.mean(axis=1) @ w[1]  # (total agents,)
    nearest = np.array([agent[a:b].max() if b > a else -2.0
                        for a, b in zip(offsets[:-1], offsets[1:])])
    loss = 2.0 * np.maximum(plan @ w[0] + nearest - 0.8, 0.0)
    return TokenDataset(
        plan_token=plan, motion_tokens=motion, offsets=offsets,
        collision_loss=loss.astype(np.float32),
        stamp_ns=np.arange(frames, dtype=np.int64) * 100_000_000,
        bag_index=np.zeros(frames, np.int32), sequence=np.arange(frames) // 10)


def _spearman(a, b):
    """Return Spearman's rho with tied values given their average rank (numpy only)."""
    def ranks(x):
        order = np.argsort(x, kind='stable')
        r = np.empty(x.size)
        r[order] = np.arange(x.size)
        _, inverse, counts = np.unique(x, return_inverse=True, return_counts=True)
        return (np.bincount(inverse, r) / counts)[inverse]
    return float(np.corrcoef(ranks(np.asarray(a)), ranks(np.asarray(b)))[0, 1])


pytestmark = pytest.mark.usefixtures('one_torch_thread')


def _settings(**kw):
    return training.TrainSettings(**{'epochs': 2, 'batch_size': 16, 'precision': 'fp32', **kw})


def test_regression_scores_rank_held_out_frames_by_their_loss():
    train, test = _planted(800, 1), _planted(300, 99)
    target = np.log1p(test.collision_loss)
    model, log = training.train_ensemble(
        train, np.arange(len(train)), CFG,
        _settings(epochs=20, batch_size=32, objective='regression'), progress=False)
    assert np.isfinite(log['epochs'][-1]['loss'])
    score, members = training.score_regression(model, test)
    assert score.shape == (300,) and members.shape == (2, 300)
    np.testing.assert_allclose(score, members.mean(axis=0), rtol=0, atol=1e-6)
    # Measured over training seeds 0..9: rho 0.69-0.72 (spread ~0.01). A scorer that ranks by
    # the planted latent itself reaches 0.75, as three quarters of the frames tie at loss 0;
    # untrained ensembles give |rho| <= 0.17. 0.6 fails a model that did not learn the loss.
    assert _spearman(score, target) > 0.6
    torch.manual_seed(0)
    assert abs(_spearman(training.score_regression(build_model(CFG), test)[0], target)) < 0.3
    empty, empty_members = training.score_regression(model, test, np.zeros(0, np.int64))
    assert empty.shape == (0,) and empty_members.shape == (2, 0)


def test_mixup_mixes_the_regression_targets(monkeypatch):
    data = _planted(96, 1)
    targets = set(np.log1p(data.collision_loss).tolist())
    seen = []
    loss_of = training.objective_loss

    def spy(settings, output, target, alpha):
        seen.append(target.detach().numpy().ravel())
        return loss_of(settings, output, target, alpha)

    monkeypatch.setattr(training, 'objective_loss', spy)
    for mixup_alpha in (0.0, 1.0):
        seen.clear()
        training.train_ensemble(data, np.arange(len(data)), CFG,
                                _settings(epochs=1, objective='regression',
                                          mixup_alpha=mixup_alpha), progress=False)
        seen_values = np.concatenate(seen)
        off_frames = [v for v in seen_values.tolist() if v not in targets]
        assert (not off_frames) if mixup_alpha == 0 else len(off_frames) > seen_values.size / 4
        assert seen_values.min() >= 0 and seen_values.max() <= max(targets) + 1e-6


def test_the_objective_is_validated_and_recorded():
    with pytest.raises(ValueError, match='objective must be one of'):
        training.TrainSettings(objective='ranking')
    assert training.TrainSettings().to_dict()['objective'] == 'classification'
    assert training.TrainSettings(objective='regression').to_dict()['objective'] == 'regression'
    unlabelled = _planted(96, 1)
    unlabelled.collision_loss[5] = np.nan
    with pytest.raises(ValueError, match='finite, non-negative collision loss'):
        training.train_ensemble(unlabelled, np.arange(96), CFG,
                                _settings(objective='regression'), progress=False)


def test_classification_training_is_unchanged_bit_for_bit():
    # With mixup (the default) so that its draws are covered too; the objectives share the
    # member subsets, which the regression run's log shows.
    data = _planted(96, 1)
    runs = [training.train_ensemble(data, np.arange(len(data)), CFG, settings, progress=False)
            for settings in (_settings(), _settings(objective='classification'),
                             _settings(objective='regression'))]
    (default, default_log), (explicit, explicit_log), (_, regression_log) = runs
    assert default_log == explicit_log
    explicit_state = explicit.state_dict()
    for name, tensor in default.state_dict().items():
        assert torch.equal(tensor, explicit_state[name]), name
    assert regression_log['subset_sizes'] == default_log['subset_sizes']
    np.testing.assert_array_equal(training.score_dataset(default, data)[0],
                                  training.score_dataset(explicit, data)[0])


def test_the_recipe_refuses_regression(tmp_path):
    data = _planted(96, 1)
    r = recipe.Recipe(ensemble=2, settings=_settings(objective='regression'),
                      widths={'n_heads': 2, 'ffn_dim': 32, 'hidden_dim': 32})
    out = tmp_path / 'ck.safetensors'
    with pytest.raises(recipe.RecipeError, match="objective 'regression' makes no checkpoint"):
        recipe.train_checkpoint(data, out, r, progress=False, log=lambda _: None)
    assert not out.exists()
    with pytest.raises(recipe.RecipeError, match='makes no checkpoint'):
        recipe.fit(data, np.arange(80), data, np.arange(80, 96), r, progress=False)
