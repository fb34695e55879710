import numpy as np
import pytest
import torch

from riskmonitor_ros.imbalance import (subset_focal_alpha, member_subsets, draw_mixup, focal_loss,
                                       mixup)


def test_bagging_split_keeps_all_positives_and_partitions_negatives():
    labels = np.array([1] * 5 + [0] * 22)
    subsets = member_subsets(labels, 4, np.random.default_rng(0))
    assert len(subsets) == 4
    negatives = []
    for b in subsets:
        assert set(np.flatnonzero(labels)) <= set(b)
        negatives += [i for i in b if not labels[i]]
    assert sorted(negatives) == list(np.flatnonzero(labels == 0))  # disjoint, complete
    assert sorted(len(b) - 5 for b in subsets) == [5, 5, 6, 6]


def test_bagging_split_refuses_impossible_splits():
    with pytest.raises(ValueError, match='positive'):
        member_subsets(np.zeros(10), 2, np.random.default_rng(0))
    with pytest.raises(ValueError, match='cannot be split'):
        member_subsets(np.array([1, 1, 0]), 2, np.random.default_rng(0))


def test_focal_alpha_matches_paper_table():
    # nuScenes-like 1:12 imbalance; paper Tab. 6: N = 1 -> 12/13, 4 -> 3/4, 12 -> 1/2.
    assert subset_focal_alpha(100, 1200, 1) == pytest.approx(12 / 13)
    assert subset_focal_alpha(100, 1200, 4) == pytest.approx(3 / 4)
    assert subset_focal_alpha(100, 1200, 12) == pytest.approx(1 / 2)


def test_focal_loss_hand_computed():
    logits = torch.tensor([0.0, 2.0])
    targets = torch.tensor([1.0, 0.0])
    p = torch.sigmoid(logits)
    # p = 0.5 for the positive: -0.25 * (0.5)^2 * log 0.5; negative: -(0.75) p^2 log(1 - p).
    expected = (-0.25 * 0.25 * np.log(0.5) - 0.75 * p[1] ** 2 * torch.log(1 - p[1])) / 2
    assert focal_loss(logits, targets, alpha=0.25, gamma=2.0).item() == pytest.approx(
        expected.item(), rel=1e-5)


def test_focal_loss_with_gamma_zero_is_weighted_cross_entropy():
    logits = torch.randn(50)
    targets = (torch.rand(50) > 0.5).float()
    bce = torch.nn.functional.binary_cross_entropy_with_logits(logits, targets)
    assert focal_loss(logits, targets, alpha=0.5, gamma=0.0).item() == pytest.approx(
        0.5 * bce.item(), rel=1e-5)


def test_focal_loss_down_weights_easy_examples():
    easy = focal_loss(torch.tensor([4.0]), torch.tensor([1.0]), 0.5)
    hard = focal_loss(torch.tensor([-4.0]), torch.tensor([1.0]), 0.5)
    assert hard / easy > 1e4


def _partner(mixed, original):
    """Return (lambda, partner index) such that mixed = lambda x_i + (1 - lambda) x_j."""
    lams, partners = [], []
    for i in range(original.shape[0]):
        if torch.allclose(mixed[i], original[i], atol=1e-6):  # drew itself as partner
            partners.append(i)
            continue
        best = None
        for j in range(original.shape[0]):
            if j == i:
                continue
            diff = original[i] - original[j]
            lam = torch.dot(mixed[i] - original[j], diff) / torch.dot(diff, diff)
            residual = torch.norm(mixed[i] - (lam * original[i] + (1 - lam) * original[j]))
            if best is None or residual < best[0]:
                best = (residual, lam, j)
        assert best[0] < 1e-4
        lams.append(best[1])
        partners.append(best[2])
    return torch.stack(lams), partners  # lambdas of the rows with another partner


def test_mixup_is_one_convex_combination_per_member():
    torch.manual_seed(0)
    e, b, a, n_m, d = 2, 6, 3, 2, 8
    plan = torch.randn(e, b, d)
    motion = torch.randn(e, b, a, n_m, d)
    mask = torch.rand(e, b, a) > 0.5
    targets = (torch.rand(e, b) > 0.5).float()
    torch.manual_seed(1)
    lam_drawn, perm = draw_mixup(e, b, 1.0, torch.Generator().manual_seed(3))
    p2, m2, mask2, t2 = mixup(plan, motion, mask, targets, lam_drawn, perm)
    for k in range(e):
        lams, partners = _partner(p2[k], plan[k])
        lam = lams[0]
        assert torch.allclose(lams, lam, atol=1e-4)  # one lambda per member and batch
        assert 0 < lam < 1
        for i, j in enumerate(partners):
            assert t2[k, i] == pytest.approx((lam * targets[k, i] + (1 - lam) * targets[k, j])
                                             .item(), abs=1e-5)
            assert torch.allclose(m2[k, i], lam * motion[k, i] + (1 - lam) * motion[k, j],
                                  atol=1e-5)
            assert torch.equal(mask2[k, i], mask[k, i] | mask[k, j])
        assert lam == pytest.approx(lam_drawn[k].item(), abs=1e-4)
    with pytest.raises(ValueError, match='positive'):
        draw_mixup(e, b, 0.0)
