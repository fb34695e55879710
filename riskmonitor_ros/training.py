"""Train a bagged RiskMonitor / LP-FCN ensemble on a TokenDataset and score datasets with it.

All members train in one loop: member i draws its batches from its own subset (all positives plus
its 1/N of the negatives), and the summed per-member losses give each member exactly the
gradient it would get alone, while the forward and backward passes stay batched.
"""
from contextlib import nullcontext
from dataclasses import asdict, dataclass
import math

import numpy as np
import torch
import torch.nn.functional as F
from tqdm import tqdm

from riskmonitor_ros.dataset import horizon_labels
from riskmonitor_ros.imbalance import (draw_mixup, focal_loss, member_subsets, mix,
                                       subset_focal_alpha)
from riskmonitor_ros.inference import inference_model, PRECISIONS, resolve_precision
from riskmonitor_ros.model import broadcast_members, build_model, predict_horizons, predict_risk

ENSEMBLE_CANDIDATES = (1, 2, 3, 4, 6, 12)  # the sizes of the paper's bagging ablation
# 'classification': focal loss on collision_loss > 0 (the paper's RiskMonitor); 'regression':
# L2 on log(1 + collision_loss), the prior loss-prediction objective the paper argues against.
OBJECTIVES = ('classification', 'regression')


@dataclass
class TrainSettings:
    """Optimisation settings; recorded in the checkpoint beside the architecture."""

    epochs: int = 20  # the paper trains 20 epochs
    lr: float = 1e-3  # the paper's learning rate, Adam
    batch_size: int = 128  # frames per member and step
    focal_gamma: float = 2.0  # the focal loss default (Lin et al.), as in the paper
    focal_alpha: float | None = None  # None: |Q| / (N|P| + |Q|) per member subset (paper, Eq. 7)
    mixup_alpha: float = 1.0  # Beta(alpha_m, alpha_m); best on NeuroNCAP, 0 disables mixup
    seed: int = 0
    precision: str = 'auto'  # 'bf16' autocast, 'fp32', or 'auto' (bf16 where the CPU has it)
    objective: str = 'classification'  # one of OBJECTIVES; only classification makes checkpoints

    def __post_init__(self):
        if self.epochs < 1 or self.batch_size < 1 or self.lr <= 0:
            raise ValueError('epochs, batch size and learning rate must be positive')
        if self.focal_alpha is not None and not 0.0 < self.focal_alpha < 1.0:
            raise ValueError(f'focal alpha must be in (0, 1), got {self.focal_alpha}')
        if self.precision not in PRECISIONS:
            raise ValueError(f'precision must be auto, bf16 or fp32, got {self.precision!r}')
        if self.objective not in OBJECTIVES:
            raise ValueError(f'objective must be one of {OBJECTIVES}, got {self.objective!r}')

    def to_dict(self):
        """Return the settings as a JSON-ready dict."""
        return asdict(self)


def autocast(precision, device):
    """Return the autocast context of a resolved precision: bfloat16 for 'bf16', none for fp32."""
    if precision == 'bf16':
        return torch.autocast(torch.device(device).type, dtype=torch.bfloat16)
    return nullcontext()


def stacked_batch(dataset, member_indices, device):
    """Return member-stacked padded tensors: (E, B, d), (E, B, A, N_m, d), (E, B, A), (E, B)."""
    e, b = len(member_indices), len(member_indices[0])
    # One padded batch of E*B frames, viewed as (E, B, ...) without a copy.
    parts = dataset.batch(np.concatenate(member_indices))
    return tuple(t.reshape(e, b, *t.shape[1:]).to(device) for t in parts)


def regression_target(dataset, member_indices, device):
    """Return log(1 + collision loss) of member-stacked frames, (E, B) float32."""
    return torch.from_numpy(np.log1p(dataset.collision_loss[np.stack(member_indices)])).to(device)


def horizon_targets(dataset, train_index, horizon_steps):
    """Return (F, H) float32 horizon labels, those of train_index set, the other frames 0."""
    targets = np.zeros((len(dataset), len(horizon_steps)), np.float32)
    targets[train_index] = horizon_labels(dataset, horizon_steps, train_index)
    return targets


def horizon_focal_alpha(targets, subsets, horizon_steps, focal_alpha=None):
    """Return each member's focal alpha per horizon, (E, H) nested lists: the subsets' rule.

    A horizon's negatives include the collision frames whose collision comes later, so its
    class ratio inside a member's subset is its own: alpha = |Q_k| / (|P_k| + |Q_k|) there, or
    the settings' fixed focal alpha.
    """
    alphas = []
    for subset in subsets:
        positives = targets[subset].sum(axis=0)  # (H,) all of a horizon's, as for the risk
        if not positives.all():
            k = horizon_steps[int(np.argmin(positives))]
            raise ValueError(f'no training frame has a collision within {k} plan steps: '
                             'that horizon cannot be trained')
        alphas.append([focal_alpha if focal_alpha is not None else
                       subset_focal_alpha(int(n), subset.size - int(n), 1) for n in positives])
    return alphas


def objective_loss(settings, output, target, alpha):
    """Return the mean over E*B of the settings' objective on member outputs (E, B)."""
    if settings.objective == 'regression':
        return F.mse_loss(output, target)
    return focal_loss(output, target, alpha, settings.focal_gamma)


def train_ensemble(dataset, train_index, cfg, settings, device='cpu', progress=True):
    """Return a trained ensemble (eval mode) and a log of per-epoch mean losses.

    With cfg.horizon_steps, each horizon shorter than the plan adds its focal loss (its own
    alpha per member subset, horizon_focal_alpha) on its mixed labels to the risk's; the
    whole plan's horizon is the risk's own output and loss.
    """
    rng = np.random.default_rng(settings.seed)
    torch.manual_seed(settings.seed)
    labels = dataset.labels[train_index]
    if cfg.horizon_steps and settings.objective != 'classification':
        raise ValueError('horizons train with the classification objective only')
    if settings.objective == 'regression':
        losses = dataset.collision_loss[train_index]
        if not (np.isfinite(losses) & (losses >= 0)).all():
            raise ValueError('regression needs a finite, non-negative collision loss on every '
                             'training frame (unlabelled frames hold NaN)')
    subsets = [train_index[s] for s in member_subsets(labels, cfg.n_members, rng)]
    n_pos = int(labels.sum())
    if settings.focal_alpha is not None:
        alphas = [settings.focal_alpha] * cfg.n_members
    else:
        alphas = [subset_focal_alpha(n_pos, b.size - n_pos, 1) for b in subsets]
    alpha = torch.tensor(alphas, device=device).unsqueeze(1)  # (E, 1)
    n_outputs = cfg.n_horizon_outputs
    if cfg.horizon_steps:
        targets = horizon_targets(dataset, train_index, cfg.horizon_steps)
        horizon_alphas = horizon_focal_alpha(targets, subsets, cfg.horizon_steps,
                                             settings.focal_alpha)
        horizon_alpha = torch.tensor(horizon_alphas, device=device)[:, None, :n_outputs]
    precision = resolve_precision(settings.precision, device)

    model = build_model(cfg).to(device).train()
    optimizer = torch.optim.Adam(model.parameters(), lr=settings.lr)
    steps = math.ceil(max(b.size for b in subsets) / settings.batch_size)
    generator = torch.Generator().manual_seed(settings.seed)
    log = []
    bar = tqdm(total=settings.epochs * steps, desc=f'train {cfg.model} x{cfg.n_members}',
               unit='step', disable=not progress, leave=False)
    for epoch in range(settings.epochs):
        # Each member walks its own shuffled subset; smaller ones wrap around to fill the epoch.
        orders = [np.resize(rng.permutation(b), steps * settings.batch_size) for b in subsets]
        total = 0.0
        for step in range(steps):
            chunk = slice(step * settings.batch_size, (step + 1) * settings.batch_size)
            batch = [o[chunk] for o in orders]
            plan, motion, mask, target = stacked_batch(dataset, batch, device)
            if settings.objective == 'regression':
                target = regression_target(dataset, batch, device)
            if n_outputs:
                horizon_target = torch.from_numpy(targets[np.stack(batch), :n_outputs])
                horizon_target = horizon_target.to(device)  # (E, B, H')
            if precision == 'fp32':  # tokens stored as bf16 (load_dataset(bf16=True)) widen
                motion = motion.float()
            mixing = None
            # Regression and the horizons mix their targets with the same lambda and partners
            # as the labels: the model is trained on the line between two frames either way.
            if settings.mixup_alpha > 0:
                mixing = draw_mixup(cfg.n_members, target.shape[1], settings.mixup_alpha,
                                    generator)
                target = mix(target, *mixing)
                if n_outputs:
                    horizon_target = mix(horizon_target, *mixing)
            with autocast(precision, device):
                logits, horizon_logits = model.forward_all(plan, motion, mask, mixup=mixing)
            loss = objective_loss(settings, logits.float(), target, alpha)
            if n_outputs:  # the sum of the horizons' mean focal losses
                loss = loss + n_outputs * focal_loss(horizon_logits[..., :n_outputs].float(),
                                                     horizon_target, horizon_alpha,
                                                     settings.focal_gamma)
            # The loss averages over E*B; times E gives the sum of per-member means.
            loss = loss * cfg.n_members
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            optimizer.step()
            total += loss.item()
            bar.update(1)
        log.append({'epoch': epoch + 1, 'loss': total / steps / cfg.n_members})
        bar.set_postfix(loss=f'{log[-1]["loss"]:.4f}')
    bar.close()
    record = {'focal_alpha': alphas, 'precision': precision, 'epochs': log,
              'subset_sizes': [int(b.size) for b in subsets]}
    if cfg.horizon_steps:
        record['horizon_focal_alpha'] = horizon_alphas
    return model.eval(), record


def score_dataset(model, dataset, index=None, batch_size=256, device='cpu', progress=False):
    """Return (ensemble risk (F,), member risks (E, F)) for the frames in `index`, in fp32.

    The trained model is folded first (the node's and score's arithmetic), a copy per call;
    callers that score many times fold once and call score_folded.
    """
    return score_folded(inference_model(model, 'fp32'), dataset, index, batch_size, device,
                        progress)


def score_folded(model, dataset, index=None, batch_size=256, device='cpu', progress=False):
    """score_dataset of a model that already is inference_model(trained, 'fp32')."""
    return _score_batches(predict_risk, model, dataset, index, batch_size, device, progress)


def score_horizons(model, dataset, index=None, batch_size=256, device='cpu', progress=False):
    """Return (horizon risks (F, H), member horizon risks (E, F, H)), scored as score_dataset."""
    return _score_batches(predict_horizons, inference_model(model, 'fp32'), dataset, index,
                          batch_size, device, progress, (len(model.cfg.horizon_steps),))


def score_regression(model, dataset, index=None, batch_size=256, device='cpu', progress=False):
    """Return (members' mean predicted log(1 + loss) (F,), member predictions (E, F)), in fp32.

    For an ensemble trained with objective 'regression': a score to rank frames by, not a
    probability. Scored like score_dataset (the folded model, the same batches).
    """
    return _score_batches(_predict_log_loss, inference_model(model, 'fp32'), dataset, index,
                          batch_size, device, progress)


@torch.no_grad()
def _predict_log_loss(model, plan_token, motion_tokens, agent_mask):
    # A folded model is in eval mode; its raw outputs are the predictions, no sigmoid.
    member = model(*broadcast_members(model.cfg.n_members, plan_token, motion_tokens,
                                      agent_mask)).float()
    return member.mean(dim=0), member


def _score_batches(predict, model, dataset, index, batch_size, device, progress, tail=()):
    # predict: (ensemble (B, *tail), members (E, B, *tail)) of a batch
    index = np.arange(len(dataset)) if index is None else np.asarray(index)
    risks, members = [], []
    for start in tqdm(range(0, index.size, batch_size), desc='score', unit='batch',
                      disable=not progress, leave=False):
        plan, motion, mask, _ = dataset.batch(index[start:start + batch_size])
        risk, member = predict(model, plan.to(device), motion.to(device, torch.float32),
                               mask.to(device))
        risks.append(risk.cpu().numpy())
        members.append(member.cpu().numpy())
    if not risks:
        return (np.zeros((0, *tail), np.float32),
                np.zeros((model.cfg.n_members, 0, *tail), np.float32))
    return np.concatenate(risks), np.concatenate(members, axis=1)
