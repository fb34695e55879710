"""Offline scoring of token bags: per-frame risk and brake decisions, a summary and metrics.

No ROS. A bag is read and padded batch by batch on a worker thread while the ensemble scores the
previous batch, so memory stays bounded however long the bag. The brake policy is the
node's own (brake.brake_series) with the frame stamps as its clock, which restarts itself at
every sequence (a stamp gap over the settings' sequence_gap_s). With a checkpoint's fused
monitor (fused_scoring), a frame with the planner's geometry is scored and braked on as the node
does: the fused risk at the fusion's threshold.
"""
from concurrent.futures import ThreadPoolExecutor
import csv
import dataclasses
from dataclasses import dataclass
import itertools
from pathlib import Path
import sys
import warnings

import numpy as np
import torch

from riskmonitor_ros import (bag, brake, dataset, fused_scoring, inference, metrics,
                             onnx_model, scene)
from riskmonitor_ros.inference import inference_model
from riskmonitor_ros.model import predict_all, predict_risk
from riskmonitor_ros.tokens import TokenContractError

# The padder copies read-only message arrays into its buffers (torch.from_numpy only as the
# source of a copy_, never written): torch's warning about non-writable arrays does not apply.
warnings.filterwarnings('ignore', message='The given NumPy array is not writable',
                        category=UserWarning, module=__name__)

# What stops one bag and not the others (scoring_workers' keep_going): the bag itself, not
# the code. Any other error is a fault of this program and stops the scoring.
BAG_ERRORS = (bag.BagError, TokenContractError, OSError)
RISK_TOPIC = '/riskmonitor/risk'  # the names of the node's outputs, so viewers line them up
BRAKE_TOPIC = '/riskmonitor/brake'
SCENE_TOPIC = '/riskmonitor/scene'


@dataclass
class BagScores:
    """Per-frame results of one bag, in the bag's frame order."""

    path: Path
    stamp_ns: np.ndarray  # (F,) int64
    sequence: np.ndarray  # (F,) int64, from 0 in each bag
    n_agents: np.ndarray  # (F,) int64
    collision_loss: np.ndarray  # (F,) float32; NaN throughout when the bag has no labels
    risk: np.ndarray  # (F,) float32, the ensemble's P(collision), or the fused one (token_risk)
    member_risk: np.ndarray  # (E, F) float32
    brake: np.ndarray  # (F,) bool
    report: bag.ReadReport
    shift_score: np.ndarray = None  # (F,) float32, NaN for a checkpoint without shift statistics
    horizon_risk: np.ndarray = None  # (H, F) float32: P(collision within each horizon)
    # With a fused monitor: the tokens' own risk (F,) float32, and which frames were fused with
    # the planner's geometry (F,) bool (inputs tokens+geometry; the others: tokens). Else None.
    token_risk: np.ndarray = None
    fused: np.ndarray = None

    @property
    def labelled(self):
        """Return whether the bag has collision-loss labels."""
        return bool(self.risk.size) and bool(np.isfinite(self.collision_loss).all())

    @property
    def labels(self):
        """Return the collision label per frame, collision loss > 0."""
        return self.collision_loss > 0

    def brake_onsets(self):
        """Return a bool mask of frames where the brake engages (a rising edge)."""
        first = np.r_[True, np.diff(self.sequence) != 0]
        before = np.r_[False, self.brake[:-1]] & ~first
        return self.brake & ~before


@dataclass
class _Batch:
    """Frames padded for one forward pass."""

    plan_token: np.ndarray  # (B, d)
    motion_tokens: torch.Tensor  # (B, A, N_m, d) of the scoring dtype, in a reused buffer
    n_agents: np.ndarray  # (B,) int64
    collision_loss: np.ndarray  # (B,) float32, NaN without labels
    stamp_ns: np.ndarray  # (B,) int64


class _Padder:
    """Pad frames into a batch buffer as they are read, while their tokens are still in cache.

    Copying each frame at once instead of stacking a batch of frames read before (megabytes,
    out of cache by then) saves a cache miss per token. The buffer has the model's
    dtype, so for bf16 the conversion happens in this one copy, on the reading thread, instead
    of in a second pass over the batch. Rows hold `capacity` agents, the most of any frame so
    far; a batch whose frames all have fewer is compacted at the end. Two buffers are used in
    turn: one is filled while the other is scored.
    """

    def __init__(self, batch_size, dtype=torch.float32):
        self._batch_size = batch_size
        self._buffers = [torch.zeros(0, dtype=dtype), torch.zeros(0, dtype=dtype)]
        self._turn = 0
        self._capacity = 0
        self._rows = None  # (batch_size, capacity, N_m, d) view of the buffer being filled
        self._count = self._a_max = 0

    def _layout(self, capacity, mode_shape):
        """Make the buffer being filled hold rows of `capacity` agents, keeping filled rows."""
        size = self._batch_size * capacity * int(np.prod(mode_shape))
        filled = self._rows[:self._count].clone() if self._count else None
        buffer = self._buffers[self._turn]
        if buffer.numel() < size:
            buffer = self._buffers[self._turn] = torch.zeros(size, dtype=buffer.dtype)
        rows = buffer[:size].view(self._batch_size, capacity, *mode_shape)
        if filled is not None:  # rows already filled move to the wider layout
            rows[:self._count, :self._capacity] = filled
            rows[:self._count, self._capacity:] = 0.0
        self._rows, self._capacity = rows, capacity

    def add(self, motion):
        """Copy one frame's (N_a, N_m, d) motion tokens into the next row; zeros pad."""
        n_agents = motion.shape[0]
        if self._rows is None or n_agents > self._capacity:
            self._layout(max(n_agents, self._capacity), motion.shape[1:])
        row = self._rows[self._count]
        row[:n_agents].copy_(torch.from_numpy(motion))
        row[n_agents:] = 0.0
        self._count += 1
        self._a_max = max(self._a_max, n_agents)

    def take(self):
        """Return the (B, A, N_m, d) batch of the rows added, A their most agents; start anew."""
        count, a_max, rows = self._count, self._a_max, self._rows
        out = rows[:count]
        if a_max < self._capacity:  # compact: each row moves towards the buffer's start
            out = rows.view(-1)[:count * rows[0, :a_max].numel()].view(
                count, a_max, *rows.shape[2:])
            for i in range(1, count):
                out[i] = rows[i, :a_max].clone()  # source and target rows may overlap
        self._turn ^= 1
        self._count = self._a_max = 0
        self._layout(self._capacity, rows.shape[2:])
        return out


def frame_topics(info):
    """Return the topics a frame of a bag needs: the tokens, and the label if the bag has it."""
    if bag.COLLISION_LOSS_TOPIC in info.topics:
        return bag.TOKEN_TOPICS
    return bag.PLAN_TOKEN_TOPIC, bag.MOTION_TOKENS_TOPIC


def read_batches(path, d, n_modes, batch_size, allow_truncated=False, report=None,
                 dtype=torch.float32, chunk_range=None, leftovers=None):
    """Yield padded batches of a bag's frames, validated against d and N_m.

    A bag without a collision-loss topic is read unlabelled (collision loss NaN). A batch's
    motion tokens (of `dtype`) live in a buffer that is refilled two batches later.
    chunk_range and leftovers read a part of the bag (bag_parts).
    """
    info = bag.read_info(path, allow_truncated=allow_truncated)
    d, n_modes = dataset.bag_geometry(info, path, d, n_modes)
    frames = bag.iter_frames(path, frame_topics(info), allow_truncated=allow_truncated,
                             report=report, chunk_range=chunk_range, leftovers=leftovers)
    return batch_frames(path, frames, d, n_modes, batch_size, dtype)


def batch_frames(path, frames, d, n_modes, batch_size, dtype=torch.float32):
    """Yield padded batches of bag.Frame items, validated against d and N_m (read_batches)."""
    padder = _Padder(batch_size, dtype)
    while True:
        plans, n_agents, losses, stamps = [], [], [], []
        for frame in itertools.islice(frames, batch_size):
            plan, motion, loss = dataset.check_frame(path, frame, d, n_modes)
            padder.add(motion)
            plans.append(plan)
            n_agents.append(motion.shape[0])
            losses.append(loss)
            stamps.append(frame.stamp_ns)
        if not plans:
            return
        yield _Batch(np.stack(plans), padder.take(), np.array(n_agents, np.int64),
                     np.asarray(losses, np.float32), np.asarray(stamps, np.int64))


# The GIL hand-over interval while the reader thread runs beside the model. The reader is
# Python (mcap records, CDR) most of the time; at Python's default of 5 ms the model thread
# waits up to that long for the GIL between two torch ops. 1 ms is the shortest interval that
# helped in benchmarks/bench_score.py (docs/performance.md); shorter was no better.
SWITCH_INTERVAL_S = 0.001


def _prefetch(iterator):
    """Yield the items of iterator while a worker thread produces the next one (one ahead)."""
    default = sys.getswitchinterval()
    sys.setswitchinterval(min(default, SWITCH_INTERVAL_S))
    try:
        with ThreadPoolExecutor(max_workers=1) as pool:
            future = pool.submit(next, iterator, None)
            while (item := future.result()) is not None:
                future = pool.submit(next, iterator, None)
                yield item
    finally:
        sys.setswitchinterval(default)


def brake_decisions(risk, stamp_ns, settings, thresholds=None):
    """Return the brake command per frame: the node's policy on the frame stamps.

    thresholds: each frame's (F,), where fused and token-only frames brake at their own.
    """
    return np.array(brake.brake_series(risk, np.asarray(stamp_ns) * 1e-9, settings, thresholds),
                    dtype=bool)


def _predict(model, batch, device):
    """Return (risk (B,), member risks (E, B), horizon risks (H, B)) of a padded batch."""
    mask = np.arange(batch.motion_tokens.shape[1]) < batch.n_agents[:, None]
    if isinstance(model, onnx_model.OnnxExport):  # backend onnxruntime
        risk, members, horizons, _ = model.graph()(
            batch.plan_token, batch.motion_tokens.float().numpy(), mask)
        return risk, members, np.ascontiguousarray(horizons.T)
    motion = batch.motion_tokens.to(device)
    plan = torch.from_numpy(batch.plan_token).to(device, motion.dtype)
    mask = torch.from_numpy(mask).to(device)
    if not model.cfg.horizon_steps:
        risk, members = predict_risk(model, plan, motion, mask)
        return risk.cpu().numpy(), members.cpu().numpy(), np.zeros((0, len(risk)), np.float32)
    out = predict_all(model, plan, motion, mask)
    return (out.risk.cpu().numpy(), out.member_risk.cpu().numpy(),
            out.horizon_risk.T.float().cpu().numpy())


def _shift_scores(shift_model, batch):
    """Return the (B,) shift score of a padded batch's frames (NaN without a shift model)."""
    if shift_model is None:
        return np.full(len(batch.n_agents), np.nan, np.float32)
    motion = batch.motion_tokens.float().numpy()  # (B, A, N_m, d)
    valid = (np.arange(motion.shape[1]) < batch.n_agents[:, None]).astype(np.float32)
    # The mean motion token over the frame's agents and modes, as shift.frame_features.
    summed = np.einsum('ba,bamd->bd', valid, motion)
    count = np.maximum(batch.n_agents * motion.shape[2], 1)[:, None].astype(np.float32)
    features = np.concatenate([batch.plan_token.astype(np.float32), summed / count], axis=1)
    return shift_model.score(features).astype(np.float32)


@dataclass
class FrameScores:
    """Per-frame model outputs of some frames, before the brake policy."""

    stamp_ns: np.ndarray  # (F,) int64
    n_agents: np.ndarray  # (F,) int64
    collision_loss: np.ndarray  # (F,) float32
    risk: np.ndarray  # (F,) float32
    member_risk: np.ndarray  # (E, F) float32
    shift_score: np.ndarray  # (F,) float32, NaN without shift statistics
    horizon_risk: np.ndarray  # (H, F) float32, H = 0 for a model without horizons

    @classmethod
    def concatenate(cls, items, n_members):
        """Join FrameScores in order; none gives zero frames of n_members members."""
        columns = list(zip(*map(dataclasses.astuple, items)))
        if not columns:
            return cls(np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0, np.float32),
                       np.zeros(0, np.float32), np.zeros((n_members, 0), np.float32),
                       np.zeros(0, np.float32), np.zeros((0, 0), np.float32))
        return cls(*(np.concatenate(c, axis=-1) for c in columns))


@dataclass(frozen=True)
class PreparedModel:
    """A model made ready to score once (prepare): folded and cast, or an ONNX export."""

    model: object  # inference.inference_model's, or an onnx_model.OnnxExport
    shift: object  # the checkpoint's shift.ShiftModel, or None
    precision: str

    @property
    def cfg(self):
        return self.model.cfg


def prepare(model, precision):
    """Return the PreparedModel of a trained module (checkpoint.load_checkpoint's) in precision
    'fp32' or 'bf16' (inference.inference_model, as the node: weights cast once), or of an
    onnx_model.OnnxExport (backend onnxruntime, its own precision); a PreparedModel as it is."""
    if isinstance(model, PreparedModel):
        return model
    shift = getattr(model, 'shift', None)  # checkpoint.load_checkpoint's
    if not isinstance(model, onnx_model.OnnxExport):
        model = inference_model(model, precision)
    return PreparedModel(model, shift, precision)


def score_batches(model, batches, precision, device='cpu', progress=None, prefetch=True):
    """Return the FrameScores of padded batches (read_batches, batch_frames).

    model: a trained module or an ONNX export, made ready here (prepare), or a PreparedModel.
    prefetch reads the next batch on a worker thread while the model scores this one; without
    it, reading and scoring take turns on one thread (a worker process of scoring_workers).
    """
    prepared = prepare(model, precision)
    parts = []
    for batch in _prefetch(batches) if prefetch else batches:
        risk, members, horizons = _predict(prepared.model, batch, device)
        parts.append(FrameScores(batch.stamp_ns, batch.n_agents, batch.collision_loss, risk,
                                 members, _shift_scores(prepared.shift, batch), horizons))
        if progress is not None:
            progress.update(len(risk))
    return FrameScores.concatenate(parts, prepared.cfg.n_members)


def score_frames(model, path, batch_size=64, precision='fp32', device='cpu',
                 allow_truncated=False, progress=None, prefetch=True, chunk_range=None,
                 leftovers=None):
    """Return (FrameScores, ReadReport) of a bag's frames, or of a part of it (chunk_range,
    leftovers: bag_parts), without the brake policy. precision, prefetch: see score_batches."""
    report = bag.ReadReport()
    batches = read_batches(path, model.cfg.d, model.cfg.n_modes, batch_size, allow_truncated,
                           report, inference.dtype_of(precision), chunk_range, leftovers)
    return score_batches(model, batches, precision, device, progress, prefetch), report


def score_bag(model, path, settings, batch_size=64, precision='fp32', device='cpu',
              allow_truncated=False, progress=None, geometry=None):
    """Score every frame of a bag and run the brake policy over it; return BagScores.

    precision: see score_batches. geometry: fused_scoring.GeometryInputs to fuse the frames
    with the bag's geometry topics as the node does (None: the tokens alone).
    """
    frames, report = score_frames(model, path, batch_size, precision, device, allow_truncated,
                                  progress)
    return with_brakes(path, frames, report, settings, geometry, allow_truncated)


def with_brakes(path, frames, report, settings, geometry=None, allow_truncated=False):
    """Return the BagScores of a bag's FrameScores in order: sequences and brake decisions.

    geometry: see score_bag.
    """
    if not frames.risk.size:
        raise bag.BagError(f'{path}: no complete token frames (plan token and motion tokens '
                           'with one stamp)')
    sequence = dataset.sequence_ids(frames.stamp_ns, settings.sequence_gap_s)
    risk, fused, thresholds = frames.risk, None, None
    if geometry is not None:
        risk, fused = fused_scoring.fuse(path, frames.stamp_ns, frames.n_agents, frames.risk,
                                         geometry, allow_truncated)
        thresholds = fused_scoring.thresholds(fused, geometry, settings.threshold)
    # The policy runs on the risks as computed (the fused ones in float64, as the node's).
    braked = brake_decisions(risk, frames.stamp_ns, settings, thresholds)
    return BagScores(Path(path), frames.stamp_ns, sequence, frames.n_agents,
                     frames.collision_loss, np.asarray(risk, np.float32), frames.member_risk,
                     braked, report, frames.shift_score, frames.horizon_risk,
                     None if geometry is None else frames.risk, fused)


def _stats(risk, braked, onsets, sequences):
    """Return frames, alarms (frames braked) and brake events (rising edges) of some frames."""
    return {'frames': int(risk.size), 'sequences': int(sequences),
            'alarms': int(braked.sum()), 'alarm_rate': float(braked.mean()),
            'brake_events': int(onsets.sum()), 'mean_risk': float(risk.mean()),
            'max_risk': float(risk.max())}


def _label_stats(risk, braked, labels):
    """Return the metrics of labelled frames and how the brake decisions meet the labels."""
    stats = {'labelled_frames': int(labels.size), 'collision_frames': int(labels.sum()),
             'metrics': metrics.classification_report(labels, risk)}
    if labels.any():
        stats['brake_recall'] = float(braked[labels].mean())  # collision frames braked
    if braked.any():
        stats['brake_precision'] = float(labels[braked].mean())  # braked frames that collide
    return stats


def summarize(results):
    """Return per-bag and overall statistics (frames, alarms, brake events, metrics).

    Fused results also count the frames of each `inputs` (tokens+geometry, tokens).
    """
    per_bag = []
    for r in results:
        stats = {'bag': str(r.path), **_stats(r.risk, r.brake, r.brake_onsets(),
                                              np.unique(r.sequence).size),
                 'incomplete_frames': r.report.incomplete_frames}
        if r.fused is not None:
            stats['inputs'] = fused_scoring.counts(r.fused)
        if r.labelled:
            stats.update(_label_stats(r.risk, r.brake, r.labels))
        per_bag.append(stats)
    overall = _stats(np.concatenate([r.risk for r in results]),
                     np.concatenate([r.brake for r in results]),
                     np.concatenate([r.brake_onsets() for r in results]),
                     sum(s['sequences'] for s in per_bag))
    if any(r.fused is not None for r in results):
        overall['inputs'] = fused_scoring.counts(np.concatenate(
            [r.fused for r in results if r.fused is not None]))
    labelled = [r for r in results if r.labelled]
    if labelled:
        overall.update(_label_stats(np.concatenate([r.risk for r in labelled]),
                                    np.concatenate([r.brake for r in labelled]),
                                    np.concatenate([r.labels for r in labelled])))
    return {'bags': per_bag, 'all': overall}


def write_csv(results, path, shift_threshold=None, horizons_s=()):
    """Write one row per frame: bag, stamp_ns, sequence, n_agents, label, risks, brake, shift.

    Fused results (BagScores.fused) add token_risk and inputs (tokens+geometry or tokens)
    after risk, as the node's ~/status. shift_score is empty for a checkpoint without shift
    statistics; `shifted` says whether it is over shift_threshold (the checkpoint's warning
    level; empty without one). horizons_s: the time-to-collision horizons, one
    risk_within_<h>s column each.
    """
    n_members = results[0].member_risk.shape[0]
    fused = any(r.fused is not None for r in results)
    with open(path, 'w', newline='') as f:
        writer = csv.writer(f)
        writer.writerow(['bag', 'stamp_ns', 'sequence', 'n_agents', 'label', 'risk']
                        + (['token_risk', 'inputs'] if fused else [])
                        + [f'member_{i}_risk' for i in range(n_members)]
                        + ['brake', 'shift_score', 'shifted']
                        + [f'risk_within_{h:g}s' for h in horizons_s])
        for r in results:
            labels = r.labels.astype(int).astype(str) if r.labelled else np.full(r.risk.size, '')
            columns = [itertools.repeat(str(r.path)), r.stamp_ns.tolist(), r.sequence.tolist(),
                       r.n_agents.tolist(), labels.tolist(),
                       [f'{x:.6f}' for x in r.risk.tolist()]]
            if fused:
                token_risk = r.risk if r.token_risk is None else r.token_risk
                columns.append([f'{x:.6f}' for x in token_risk.tolist()])
                columns.append(np.where(r.fused, fused_scoring.FUSED, fused_scoring.TOKENS)
                               .tolist() if r.fused is not None else [''] * r.risk.size)
            columns += [[f'{x:.6f}' for x in m.tolist()] for m in r.member_risk]
            columns.append(r.brake.astype(int).tolist())
            shift = (np.full(r.risk.size, np.nan) if r.shift_score is None
                     else r.shift_score.astype(np.float64))
            columns.append(['' if np.isnan(x) else f'{x:.6g}' for x in shift.tolist()])
            columns.append(['' if np.isnan(x) or shift_threshold is None
                            else str(int(x > shift_threshold)) for x in shift.tolist()])
            if horizons_s:
                columns += [[f'{x:.6f}' for x in h.tolist()] for h in r.horizon_risk]
            writer.writerows(zip(*columns))


def write_results_bag(result, path, custom_data=None, with_scene=False,
                      allow_truncated=False):
    """Write a rosbag2 MCAP bag of /riskmonitor/risk and /riskmonitor/brake at the frame stamps.

    with_scene: also SCENE_TOPIC, a visualization_msgs/MarkerArray per frame (scene.py) drawn
    from the source bag's geometry topics (the ego alone where a frame has none), so that the
    bag opens in Foxglove's 3D panel with the risk beside it.
    """
    geometry = _geometry_by_stamp(result.path, allow_truncated) if with_scene else None
    with bag.BagWriter(path, custom_data=custom_data, overwrite=True) as writer:
        for stamp, risk, braked in zip(result.stamp_ns.tolist(), result.risk.tolist(),
                                       result.brake.tolist()):
            writer.write_message(RISK_TOPIC, 'std_msgs/msg/Float32', {'data': risk}, stamp)
            writer.write_message(BRAKE_TOPIC, 'std_msgs/msg/Bool', {'data': braked}, stamp)
            if geometry is not None:
                frame = scene.frame_scene(geometry(stamp), risk, braked)
                writer.write_message(SCENE_TOPIC, 'visualization_msgs/msg/MarkerArray',
                                     scene.marker_array(frame, stamp), stamp)
    return Path(path)


def _geometry_by_stamp(path, allow_truncated):
    """Return stamp -> {topic: array} of a bag's geometry frames, read along in frame order
    (the results' order); a stamp without geometry gives {}."""
    frames = bag.iter_frames(path, topics=bag.PREDICTION_TOPICS, allow_truncated=allow_truncated)
    pending = {}

    def lookup(stamp_ns):
        while stamp_ns not in pending:
            frame = next(frames, None)
            if frame is None:
                break
            pending[frame.stamp_ns] = frame.tensors
        return pending.pop(stamp_ns, {})
    return lookup
