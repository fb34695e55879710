"""The fused monitor: logistic stacking of the tokens' risk and the planner's geometry."""
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from sklearn.linear_model import LogisticRegression
from sklearn.metrics import average_precision_score

from riskmonitor_bench.evaluation.fusion import Fused
from riskmonitor_ros import fusion
from riskmonitor_ros.fusion import fit_logistic
from riskmonitor_ros.tokens import TokenContractError


class Fixed:
    """A fitted method whose scores are given per frame set."""

    sigma0 = 1.0  # as a fitted GMM has

    def __init__(self, key):
        self.key = key

    def score(self, frames):
        return getattr(frames, self.key)


def _frames(n, rng):
    labels = rng.random(n) < 0.2
    # The monitor sees the label through heavy noise; RBD sees it well but only for half the
    # positives (its 'perception' missed the others), GMM is noise.
    monitor = 1 / (1 + np.exp(-(1.5 * labels + rng.normal(0, 1.0, n))))
    seen = labels & (rng.random(n) < 0.5)
    rbd = np.where(seen, rng.uniform(0.5, 3.0, n), 0.0)
    gmm = rng.uniform(0.01, 0.99, n)
    return SimpleNamespace(labels=labels, monitor=monitor, rbd=rbd, gmm=gmm)


def _fused():
    return Fused(Fixed('monitor'), Fixed('rbd'), Fixed('rbd'), Fixed('gmm'))


def test_logistic_fit_matches_scikit_learn():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(2000, 3))
    y = (x @ [1.5, -2.0, 0.0] + 0.3 + rng.logistic(size=2000)) > 0
    weights, bias = fit_logistic(x, y, l2=1e-2)
    # scikit-learn's C is 1 / (n l2) for the mean loss plus l2 / 2 |w|^2.
    ref = LogisticRegression(C=1 / (len(y) * 1e-2)).fit(x, y)
    assert weights == pytest.approx(ref.coef_[0], abs=1e-3)
    assert bias == pytest.approx(ref.intercept_[0], abs=1e-3)


def test_fusion_beats_each_input_on_fresh_frames():
    rng = np.random.default_rng(1)
    val, test = _frames(4000, rng), _frames(4000, rng)
    fused = _fused()
    fused.fit(val)
    ap = {name: average_precision_score(test.labels, getattr(test, name))
          for name in ('monitor', 'rbd')}
    ap_fused = average_precision_score(test.labels, fused.score(test))
    assert ap_fused > max(ap.values()) + 0.05
    weights = fused.describe()['features']
    assert weights['riskmonitor_logit'] > 0 and abs(weights['gmm_logit']) < 0.2
    assert 0 < fused.threshold < 1


def test_cross_validated_ap_holds_out_whole_sequences_and_decides_on_validation():
    rng = np.random.default_rng(2)
    val = _frames(3000, rng)
    groups = np.repeat(np.arange(100), 30)  # 100 sequences of 30 frames
    scores = np.stack([val.rbd, val.rbd, val.gmm], axis=1)
    cv = fusion.cross_validated_ap(val.monitor, scores, val.labels, groups, sigma0=1.0)
    in_sample = fusion.fit_stacker(val.monitor, scores, val.labels, 1.0)
    # Out of fold the stacker still beats both inputs here, and in sample it is no worse.
    ap_monitor = average_precision_score(val.labels, val.monitor)
    assert ap_monitor + 0.05 < cv <= in_sample.validation['ap_fused'] + 0.01
    in_sample.validation['ap_fused_cv'] = cv
    assert fusion.beats_tokens(in_sample)
    # Tokens that already rank every frame right cannot be beaten: the tokens are kept alone.
    perfect = np.where(val.labels, 0.9, 0.1)
    in_sample.validation.update(ap_tokens=1.0, ap_fused_cv=fusion.cross_validated_ap(
        perfect, scores, val.labels, groups, sigma0=1.0))
    assert not fusion.beats_tokens(in_sample)
    # A fold whose complement holds one class only gives no figure (and never 'beats').
    assert fusion.cross_validated_ap(val.monitor, scores, np.arange(3000) < 30, groups,
                                     sigma0=1.0) is None


def test_fusion_needs_both_classes_and_a_fit():
    rng = np.random.default_rng(2)
    frames = _frames(100, rng)
    with pytest.raises(RuntimeError, match='fit'):
        _fused().score(frames)
    frames.labels[:] = False
    with pytest.raises(ValueError, match='both classes'):
        _fused().fit(frames)


# ----------------------------------------------------------------------- the node's fusion

SAMPLE = Path(__file__).resolve().parents[2] / 'bags' / 'sample_test'


@pytest.fixture(scope='module')
def sample():
    from riskmonitor_bench.evaluation.frames import load_planner_frames
    from riskmonitor_ros import dataset

    data = dataset.load_dataset([SAMPLE])
    return data, load_planner_frames([SAMPLE]), fusion.load_geometry(data, data.n_modes)


def test_the_node_geometry_scores_as_the_benchmark_baselines(sample):
    from riskmonitor_bench.evaluation import baselines

    data, frames, geometry = sample
    assert len(geometry) == len(data) == len(frames)
    scores = fusion.geometric_scores(geometry, sigma0=0.7)
    gmm = baselines.GMM(sigma0=0.7)
    np.testing.assert_allclose(scores[:, 0], baselines.RBD(mode='all').score(frames), atol=1e-9)
    np.testing.assert_allclose(scores[:, 1], baselines.RBD(mode='top').score(frames), atol=1e-9)
    np.testing.assert_allclose(scores[:, 2], gmm.score(frames), rtol=1e-9, atol=1e-300)


def test_fit_fusion_on_validation_frames_and_its_record(sample):
    data, _, geometry = sample
    rng = np.random.default_rng(0)
    token_risk = np.clip(0.3 * data.labels + rng.uniform(0, 0.7, len(data)), 0, 1)
    fitted = fusion.fit_fusion(token_risk, geometry, data.labels)
    assert fitted.sigma0 in fusion.SIGMA0_GRID and 0 < fitted.threshold < 1
    v = fitted.validation
    assert v['ap_fused'] >= max(v['ap_tokens'], v['ap_gmm']) - 0.02
    again = fusion.Fusion.from_dict(fitted.to_dict())
    np.testing.assert_allclose(again.score(token_risk, geometry),
                               fitted.score(token_risk, geometry))
    with pytest.raises(ValueError, match='malformed'):
        fusion.Fusion.from_dict({'weights': [1.0]})


def _arrays(n_agents=2, n_modes=6, n_steps=6):
    return {fusion.WAYPOINTS: np.zeros((n_steps, 2)),
            fusion.TRAJECTORIES: np.zeros((n_agents * n_modes, n_steps * 2)),
            fusion.MODE_SCORES: np.full((n_agents, n_modes), 1 / n_modes),
            fusion.BOXES: np.zeros((n_agents, 5))}


@pytest.mark.parametrize('kind,value,match', [
    (fusion.WAYPOINTS, np.zeros((6, 3)), 'expected N_T x 2'),
    (fusion.BOXES, np.zeros((2, 4)), 'expected N_a x 5'),
    (fusion.MODE_SCORES, np.zeros((2, 5)), 'expected 2 x 6'),
    (fusion.MODE_SCORES, np.full((2, 6), 1.5), r'outside \[0, 1\]'),
    (fusion.TRAJECTORIES, np.zeros((12, 10)), r'expected 12 x 12'),
])
def test_malformed_predictions_break_the_contract(kind, value, match):
    arrays = _arrays()
    arrays[kind] = value
    with pytest.raises(TokenContractError, match=match):
        fusion.check_geometry(arrays, 6, stamp_ns=5)
    good = fusion.check_geometry(_arrays(), 6)
    assert good.trajectories.shape == (2, 6, 6, 2)
    with pytest.raises(TokenContractError, match='motion tokens hold 3'):
        fusion.check_geometry(_arrays(), 6, n_agents=3)
    assert fusion.check_geometry(_arrays(n_agents=0), 6).boxes.shape == (0, 5)
