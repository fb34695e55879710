"""Class-imbalance tools of the paper (Sec. 3.3): bagging with undersampling, focal loss, mixup.

Bagging's samples are called member subsets here: "bag" means a rosbag in this package.
"""
import numpy as np
import torch
import torch.nn.functional as F


def member_subsets(labels, n_members, rng):
    """Return one index array per member: all positives plus a 1/N share of the negatives.

    The negatives Q are shuffled and split into N near-equal disjoint subsets Q_1..Q_N; member i
    trains on P + Q_i.
    """
    labels = np.asarray(labels).astype(bool)
    if n_members < 1:
        raise ValueError(f'ensemble size must be >= 1, got {n_members}')
    positives = np.flatnonzero(labels)
    negatives = rng.permutation(np.flatnonzero(~labels))
    if positives.size == 0:
        raise ValueError('bagging needs at least one positive (collision) frame')
    if negatives.size < n_members:
        raise ValueError(f'{negatives.size} negative frames cannot be split into '
                         f'{n_members} member subsets')
    return [np.sort(np.concatenate([positives, subset]))
            for subset in np.array_split(negatives, n_members)]


def subset_focal_alpha(n_positive, n_negative, n_members):
    """Return alpha = |Q| / (N |P| + |Q|), the inverse class ratio inside each subset."""
    if n_positive < 1 or n_negative < 1 or n_members < 1:
        raise ValueError('focal alpha needs positives, negatives and a positive ensemble size')
    return n_negative / (n_members * n_positive + n_negative)


def focal_loss(logits, targets, alpha, gamma=2.0):
    """Return the mean binary focal loss; `targets` may be soft (mixup) in [0, 1].

    FL = -alpha t (1-p)^gamma log p - (1-alpha) (1-t) p^gamma log(1-p), with p = sigmoid(logit);
    alpha weights the positive (collision) class. `alpha` may be a tensor broadcastable to
    `logits` (one value per ensemble member).
    """
    log_p = F.logsigmoid(logits)
    log_not_p = F.logsigmoid(-logits)
    p = log_p.exp()
    loss = -(alpha * targets * (1 - p).pow(gamma) * log_p
             + (1 - alpha) * (1 - targets) * p.pow(gamma) * log_not_p)
    return loss.mean()


def draw_mixup(n_members, batch_size, alpha_m, generator=None):
    """Return (lambda (E,), partner permutation (E, B)), one Beta(alpha_m, alpha_m) per member.

    Zhang et al. draw one lambda per batch; each ensemble member gets its own batch, lambda and
    partners.
    """
    if alpha_m <= 0:
        raise ValueError(f'mixup alpha must be positive, got {alpha_m}')
    lam = torch.distributions.Beta(float(alpha_m), float(alpha_m)).sample((n_members,))
    perm = torch.stack([torch.randperm(batch_size, generator=generator)
                        for _ in range(n_members)])
    return lam, perm


def mix(x, lam, perm):
    """Return lambda x + (1 - lambda) x[partner] along the batch axis; x is (E, B, ...)."""
    partner = x[torch.arange(x.shape[0]).unsqueeze(1), perm]
    lam = lam.to(x.dtype).view(-1, *([1] * (x.dim() - 1)))
    return lam * x + (1 - lam) * partner


def mixup(plan_token, motion_tokens, agent_mask, targets, lam, perm):
    """Return inputs and targets mixed with their partners (the reference definition).

    Agents are mixed slot by slot over the padded agent axis; a slot is real if it is real in
    either frame. Shapes: plan (E, B, d), motion (E, B, A, N_m, d), mask (E, B, A),
    targets (E, B). Training does not call this on the raw motion tokens: the models mix the
    output of their first (affine) motion layer, which is the same thing at a sixth of the
    memory traffic (see RiskMonitor.forward).
    """
    partner_mask = agent_mask[torch.arange(agent_mask.shape[0]).unsqueeze(1), perm]
    return (mix(plan_token, lam, perm), mix(motion_tokens, lam, perm),
            agent_mask | partner_mask, mix(targets, lam, perm))
