"""Token datasets: frames of token bags held compactly in memory, padded into batches on demand.

Motion tokens of all frames live in one (total agents, N_m, d) array with per-frame offsets, so a
30,000-frame set with 50 agents costs its raw size once, not the padded size.
"""
from dataclasses import dataclass, field
import hashlib
import json
from pathlib import Path

import numpy as np
import torch

from riskmonitor_ros import bag, tokens
from riskmonitor_ros.bag import META_D, META_N_MODES  # defined with the bag format
from riskmonitor_ros.brake import SEQUENCE_GAP_S
from riskmonitor_ros.model import check_horizon_steps


@dataclass
class TokenDataset:
    """Frames of one or more token bags: tokens, labels and where each frame came from."""

    plan_token: np.ndarray  # (F, d) float32
    motion_tokens: np.ndarray  # (total agents, N_m, d): float32, or int16 holding bfloat16 bits
    offsets: np.ndarray  # (F + 1,) int64; frame i owns agents offsets[i]:offsets[i+1]
    collision_loss: np.ndarray  # (F,) float32; label = loss > 0
    stamp_ns: np.ndarray  # (F,) int64
    bag_index: np.ndarray  # (F,) int32 into bag_paths
    sequence: np.ndarray  # (F,) int64, unique over the whole dataset
    bag_paths: list = field(default_factory=list)
    fingerprint: str = ''
    # (F, N_T) float32, the collision loss at each plan step (bag.COLLISION_LOSS_STEPS_TOPIC);
    # NaN rows where a frame has none, (F, 0) when no frame has any. None: no frame has any.
    collision_loss_steps: np.ndarray = None

    def __post_init__(self):
        if self.collision_loss_steps is None:
            self.collision_loss_steps = np.full((len(self), 0), np.nan, np.float32)
        if self.collision_loss_steps.shape[0] != len(self):
            raise ValueError(f'collision_loss_steps has {self.collision_loss_steps.shape[0]} '
                             f'rows for {len(self)} frames')

    @property
    def labels(self):
        """Return the training label, collision loss > 0."""
        return self.collision_loss > 0

    @property
    def d(self):
        """Return the token width."""
        return self.plan_token.shape[1]

    @property
    def n_modes(self):
        """Return N_m."""
        return self.motion_tokens.shape[1]

    def __len__(self):
        return self.plan_token.shape[0]

    @property
    def has_loss_steps(self):
        """Return (F,) bool: whether each frame has its per-step collision loss."""
        if self.collision_loss_steps.shape[1] == 0:
            return np.zeros(len(self), dtype=bool)
        return ~np.isnan(self.collision_loss_steps[:, 0])  # a row is all NaN or all finite

    def n_agents(self):
        """Return N_a per frame."""
        return np.diff(self.offsets)

    def subset(self, index):
        """Return the frames at integer positions `index` as a TokenDataset (copies)."""
        index = np.asarray(index, dtype=np.int64)
        counts = self.n_agents()[index]
        rows = (np.concatenate([np.arange(self.offsets[i], self.offsets[i + 1]) for i in index])
                if index.size else np.zeros(0, np.int64))
        return TokenDataset(
            plan_token=self.plan_token[index], motion_tokens=self.motion_tokens[rows],
            offsets=np.r_[0, np.cumsum(counts)].astype(np.int64),
            collision_loss=self.collision_loss[index], stamp_ns=self.stamp_ns[index],
            bag_index=self.bag_index[index], sequence=self.sequence[index],
            bag_paths=list(self.bag_paths), fingerprint=self.fingerprint,
            collision_loss_steps=self.collision_loss_steps[index])

    def batch(self, index, a_max=None):
        """Return padded tensors (plan (B, d), motion (B, A, N_m, d), mask (B, A), labels (B,)).

        A is the largest N_a in the batch, or `a_max` when given.
        """
        index = np.asarray(index)
        counts = self.n_agents()[index]
        if a_max is None:
            a_max = int(counts.max()) if index.size else 0
        motion = np.zeros((index.size, a_max, self.n_modes, self.d), self.motion_tokens.dtype)
        mask = np.zeros((index.size, a_max), dtype=bool)
        for row, (i, n) in enumerate(zip(index, counts)):
            motion[row, :n] = self.motion_tokens[self.offsets[i]:self.offsets[i] + n]
            mask[row, :n] = True
        motion = torch.from_numpy(motion)
        if motion.dtype == torch.int16:  # bfloat16 bits; all-zero bits are 0.0 in bfloat16
            motion = motion.view(torch.bfloat16)
        return (torch.from_numpy(self.plan_token[index]), motion,
                torch.from_numpy(mask), torch.from_numpy(self.labels[index].astype(np.float32)))


def sequence_ids(stamp_ns, gap_s):
    """Number contiguous runs of frames: a new sequence starts after a gap longer than gap_s."""
    stamp_ns = np.asarray(stamp_ns, dtype=np.int64)
    if stamp_ns.size == 0:
        return np.zeros(0, dtype=np.int64)
    gaps = np.diff(stamp_ns) > gap_s * 1e9
    return np.r_[0, np.cumsum(gaps)].astype(np.int64)


def bag_geometry(info, path, d, n_modes):
    """Return (d, n_modes) from the caller or the bag's custom_data, refusing conflicts."""
    meta_d = info.custom_data.get(META_D)
    meta_m = info.custom_data.get(META_N_MODES)
    d = d if d is not None else (int(meta_d) if meta_d else None)
    if n_modes is None:
        if not meta_m:
            raise bag.BagError(f'{path}: custom_data has no {META_N_MODES}; pass --n-modes')
        n_modes = int(meta_m)
    elif meta_m and int(meta_m) != n_modes:
        raise bag.BagError(f'{path}: bag records N_m = {meta_m} but {n_modes} was expected')
    if d is not None and meta_d and int(meta_d) != d:
        raise bag.BagError(f'{path}: bag records d = {meta_d} but {d} was expected')
    return d, n_modes


def check_frame(path, frame, d, n_modes):
    """Return (plan (d,), motion (N_a, N_m, d), collision loss) of a bag.Frame, validated.

    The collision loss is NaN when the frame has none (an unlabelled bag). Raises bag.BagError
    naming the file, topic and stamp.
    """
    t, stamp = frame.tensors, frame.stamp_ns
    try:
        plan = tokens.check_plan_token(t[bag.PLAN_TOKEN_TOPIC], d, bag.PLAN_TOKEN_TOPIC, stamp)
        motion = tokens.check_motion_tokens(t[bag.MOTION_TOKENS_TOPIC], d, n_modes,
                                            bag.MOTION_TOKENS_TOPIC, stamp)
        loss = float('nan')
        if bag.COLLISION_LOSS_TOPIC in t:
            loss = tokens.check_collision_loss(t[bag.COLLISION_LOSS_TOPIC],
                                               bag.COLLISION_LOSS_TOPIC, stamp)
    except tokens.TokenContractError as err:
        raise bag.BagError(f'{path}: {err}') from None
    return plan, motion, loss


def check_loss_steps(path, matrix, stamp_ns, loss, n_steps=None):
    """Return the (N_T,) per-step collision loss of a 1 x N_T tensor, validated.

    The steps must be finite and >= 0, N_T wide when n_steps is given, and sum to the frame's
    collision loss (relative 1e-4, absolute 1e-6), positive exactly where the loss is: the
    longest horizon's label is then the frame's label. Raises bag.BagError naming the file,
    topic and stamp.
    """
    topic = bag.COLLISION_LOSS_STEPS_TOPIC
    steps = np.asarray(matrix, dtype=np.float32)
    if steps.ndim != 2 or steps.shape[0] != 1 or steps.shape[1] < 1:
        what = f'collision loss steps are {" x ".join(map(str, steps.shape))}, expected 1 x N_T'
    elif n_steps is not None and steps.shape[1] != n_steps:
        what = (f'collision loss steps are 1 x {steps.shape[1]}, expected 1 x {n_steps} as in '
                'the frames before')
    elif not np.isfinite(steps).all():
        what = 'collision loss steps are not all finite'
    elif (steps < 0).any():
        what = f'collision loss steps have a negative value, {float(steps.min())}'
    elif not np.isnan(loss) and (
            not np.isclose(steps.sum(dtype=np.float64), loss, rtol=1e-4, atol=1e-6)
            or bool((steps > 0).any()) != (loss > 0)):
        what = (f'collision loss steps sum to {steps.sum(dtype=np.float64):.9g}, but the '
                f'collision loss is {loss:.9g}')
    else:
        return steps[0]
    raise bag.BagError(f'{path}: {tokens.TokenContractError(what, topic, stamp_ns)}')


def horizon_labels(dataset, horizon_steps, index=None):
    """Return (F, H) bool: a collision within each horizon, sum(loss steps[:k]) > 0 per k.

    horizon_steps: increasing step counts, 1 to N_T (N_T steps cover the whole plan). Raises
    ValueError when a frame (of `index`, default all) has no per-step loss.
    """
    index = np.arange(len(dataset)) if index is None else np.asarray(index)
    missing = int((~dataset.has_loss_steps[index]).sum())
    if missing:
        raise ValueError(f'{missing} of {index.size} frames have no per-step collision loss '
                         f'({bag.COLLISION_LOSS_STEPS_TOPIC}): horizon labels need it on every '
                         'frame (bags recorded before it have none)')
    steps = dataset.collision_loss_steps[index]
    check_horizon_steps(horizon_steps, steps.shape[1])
    within = np.logical_or.accumulate(steps > 0, axis=1)  # (F, N_T): a loss by step k
    return within[:, np.asarray(horizon_steps, dtype=np.int64) - 1]


def _store(motion, bf16):
    if not bf16:
        return motion
    # The decoded message buffers are read-only; bfloat16 rounding makes the copy anyway.
    return torch.tensor(motion).to(torch.bfloat16).view(torch.int16).numpy()


def load_dataset(bag_paths, d=None, n_modes=None, sequence_gap_s=SEQUENCE_GAP_S, bf16=False,
                 progress=None, reports=None, allow_truncated=False):
    """Read token bags into a TokenDataset, validating every tensor against d and N_m.

    d and N_m default to what the bags record in custom_data (d also to the first plan token).
    `bf16` keeps the motion tokens as bfloat16, half the memory, for bf16 training.
    A frame that lacks one of the three tensors is counted in `reports` (one bag.ReadReport per
    bag, appended) and not loaded. The per-step collision loss (bag.COLLISION_LOSS_STEPS_TOPIC)
    is optional: frames without it get a NaN row of collision_loss_steps. A bag cut short (a
    killed recorder) is an error unless allow_truncated, which loads the frames before the cut
    and flags the report. Raises bag.BagError naming the file, topic and stamp.
    """
    plans, motions, counts, losses, stamps, bag_ids, seqs = [], [], [], [], [], [], []
    loss_steps = []  # (N_T,) per frame, None where it has none
    n_steps = None  # N_T, fixed by the first frame that has the steps
    hasher = hashlib.sha256()
    seq_base = 0
    for b, path in enumerate(bag_paths):
        info = bag.read_info(path, allow_truncated=allow_truncated)
        d, n_modes = bag_geometry(info, path, d, n_modes)
        report = bag.ReadReport()
        bag_stamps = []
        topics, late_steps = _frame_topics(path, info, allow_truncated)
        for frame in bag.iter_frames(path, topics, report=report,
                                     allow_truncated=allow_truncated):
            d = d if d is not None else frame.tensors[bag.PLAN_TOKEN_TOPIC].shape[-1]
            plan, motion, loss = check_frame(path, frame, d, n_modes)
            steps = frame.tensors.get(bag.COLLISION_LOSS_STEPS_TOPIC)
            if late_steps is not None:
                steps = late_steps.get(frame.stamp_ns)
            if steps is not None:
                steps = check_loss_steps(path, steps, frame.stamp_ns, loss, n_steps)
                n_steps = steps.size
            plans.append(plan)
            motions.append(_store(motion, bf16))
            counts.append(motion.shape[0])
            losses.append(loss)
            loss_steps.append(steps)
            bag_stamps.append(frame.stamp_ns)
            hasher.update(frame.stamp_ns.to_bytes(8, 'little', signed=True))
            hasher.update(plan.tobytes())
            hasher.update(np.float32(loss).tobytes())
            if steps is not None:  # frames without steps hash as they did before them
                hasher.update(steps.tobytes())
            if progress is not None:
                progress.update(1)
        if reports is not None:
            reports.append(report)
        bag_stamps = np.asarray(bag_stamps, dtype=np.int64)
        stamps.append(bag_stamps)
        bag_ids.append(np.full(bag_stamps.size, b, dtype=np.int32))
        local = sequence_ids(bag_stamps, sequence_gap_s)
        seqs.append(local + seq_base)
        seq_base += int(local.max()) + 1 if local.size else 0
    if not plans:
        raise bag.BagError(f'no complete token frames in {", ".join(map(str, bag_paths))}')
    return TokenDataset(
        plan_token=np.stack(plans).astype(np.float32),
        motion_tokens=np.concatenate(motions),
        offsets=np.r_[0, np.cumsum(counts)].astype(np.int64),
        collision_loss=np.asarray(losses, dtype=np.float32),
        stamp_ns=np.concatenate(stamps),
        bag_index=np.concatenate(bag_ids),
        sequence=np.concatenate(seqs),
        bag_paths=[str(Path(p)) for p in bag_paths],
        fingerprint='sha256:' + hasher.hexdigest(),
        collision_loss_steps=np.stack([np.full(n_steps or 0, np.nan, np.float32)
                                       if s is None else s for s in loss_steps]),
    )


def _frame_topics(path, info, allow_truncated):
    """Return (topics to read frames of, {stamp: steps} read apart, or None) for a bag.

    A bag with the steps on every frame (as many steps as losses; the benchmark world's) reads
    them with the frame and requires them: they follow the loss at the same log time, and
    iter_frames drops an optional topic that comes after its frame is complete. A bag with
    them on some frames only reads them in a second pass, by stamp.
    """
    steps_topic = bag.COLLISION_LOSS_STEPS_TOPIC
    n_steps = info.message_counts.get(steps_topic, 0)
    if steps_topic not in info.topics or n_steps == 0:
        return bag.TOKEN_TOPICS, None
    if n_steps == info.message_counts.get(bag.COLLISION_LOSS_TOPIC):
        return (*bag.TOKEN_TOPICS, steps_topic), None
    return bag.TOKEN_TOPICS, {f.stamp_ns: f.tensors[steps_topic] for f in bag.iter_frames(
        path, steps_topic, allow_truncated=allow_truncated)}


def split_by_sequence(dataset, val_fraction, rng):
    """Return (train index, val index) with whole sequences on each side, never single frames.

    Sequences are shuffled and taken into validation until it holds `val_fraction` of the
    frames; with a single sequence the validation split is empty.
    """
    if not 0.0 <= val_fraction < 1.0:
        raise ValueError(f'validation fraction must be in [0, 1), got {val_fraction}')
    sequences, sizes = np.unique(dataset.sequence, return_counts=True)
    order = rng.permutation(sequences.size)
    val_sequences, val_frames = [], 0
    for i in order[:-1]:  # at least one sequence always stays in training
        if val_frames >= val_fraction * len(dataset):
            break
        val_sequences.append(sequences[i])
        val_frames += sizes[i]
    is_val = np.isin(dataset.sequence, val_sequences)
    return np.flatnonzero(~is_val), np.flatnonzero(is_val)


def describe(dataset):
    """Return a JSON-ready summary (sizes and class balance) of a dataset."""
    labels = dataset.labels
    return {
        'frames': len(dataset), 'positives': int(labels.sum()),
        'sequences': int(np.unique(dataset.sequence).size),
        'bags': len(dataset.bag_paths), 'mean_agents': float(dataset.n_agents().mean()),
        'fingerprint': dataset.fingerprint,
    }


def dump_json(obj, path):
    """Write obj as indented JSON."""
    Path(path).write_text(json.dumps(obj, indent=2, sort_keys=True) + '\n')
