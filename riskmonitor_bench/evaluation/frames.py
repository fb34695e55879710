"""The planner's own outputs per frame of sim token bags, for the prediction-driven baselines.

RiskMonitor reads the tokens; RBD, GMM and MC Dropout read what the planner predicted: its plan
waypoints, the perceived agents' boxes with their multimodal trajectories and mode scores, and
its plan token. Frames come in the order and with the stamps of dataset.load_dataset on the same
bags, so every method's scores line up with RiskMonitor's frame by frame.
"""
from dataclasses import dataclass, field
import json
from pathlib import Path

import numpy as np

from riskmonitor_ros import bag, dataset, tokens
from riskmonitor_ros.brake import SEQUENCE_GAP_S
from riskmonitor_bench.sim.generate import META_RUNS

NEEDED_TOPICS = bag.TOKEN_TOPICS + bag.PREDICTION_TOPICS
UNKNOWN_TYPE = 'unknown'


@dataclass
class PlannerFrames:
    """The planner's outputs and labels per frame of one or more token bags, in bag order."""

    stamp_ns: np.ndarray  # (F,) int64
    plan_token: np.ndarray  # (F, d) float32
    plan_waypoints: np.ndarray  # (F, T, 2) float32, ego frame, m
    trajectories: list  # F arrays (N_a, N_m, T, 2) float32, ego frame, m
    mode_scores: list  # F arrays (N_a, N_m) float32, probabilities per agent
    agent_boxes: list  # F arrays (N_a, 5) float32: x, y, length, width, heading (ego frame)
    collision_loss: np.ndarray  # (F,) float32; label = loss > 0
    bag_index: np.ndarray  # (F,) int32 into bag_paths
    sequence: np.ndarray  # (F,) int64, unique over all bags
    scene: np.ndarray  # (F,) str, the run's scene, or '<bag name>/seq<k>' outside any run
    scenario_type: np.ndarray  # (F,) str: stationary, frontal, side, nominal or unknown
    bag_paths: list = field(default_factory=list)
    # The same frames' tokens (dataset.TokenDataset), for the methods that read tokens; set by
    # whoever loads both (evaluation.paper.load_set).
    tokens: object = None

    @property
    def labels(self):
        """Return the label, collision loss > 0."""
        return self.collision_loss > 0

    def __len__(self):
        return self.stamp_ns.shape[0]

    def n_agents(self):
        """Return N_a per frame."""
        return np.array([b.shape[0] for b in self.agent_boxes], dtype=np.int64)

    def subset(self, index):
        """Return the frames at `index` (integer positions or a boolean mask) as PlannerFrames."""
        index = np.asarray(index)
        if index.dtype == bool:
            index = np.flatnonzero(index)
        return PlannerFrames(
            stamp_ns=self.stamp_ns[index], plan_token=self.plan_token[index],
            plan_waypoints=self.plan_waypoints[index],
            trajectories=[self.trajectories[i] for i in index],
            mode_scores=[self.mode_scores[i] for i in index],
            agent_boxes=[self.agent_boxes[i] for i in index],
            collision_loss=self.collision_loss[index], bag_index=self.bag_index[index],
            sequence=self.sequence[index], scene=self.scene[index],
            scenario_type=self.scenario_type[index], bag_paths=list(self.bag_paths),
            tokens=None if self.tokens is None else self.tokens.subset(index))


def _shape_error(path, stamp_ns, topic, shape, expected):
    return bag.BagError(f'{path}: {topic} at stamp {stamp_ns} has shape {tuple(shape)}, '
                        f'expected {expected}')


def _frame_arrays(path, frame, d, n_modes, n_steps):
    """Return (plan (d,), loss, waypoints (T, 2), trajectories, scores, boxes) of a frame."""
    plan, motion, loss = dataset.check_frame(path, frame, d, n_modes)
    t, stamp = frame.tensors, frame.stamp_ns
    n_a = motion.shape[0]
    waypoints = t[bag.PLAN_WAYPOINTS_TOPIC]
    n_steps = waypoints.shape[0] if n_steps is None else n_steps
    expected = {
        bag.PLAN_WAYPOINTS_TOPIC: (n_steps, 2),
        bag.AGENT_TRAJECTORIES_TOPIC: (n_a * n_modes, n_steps * 2),
        bag.MODE_SCORES_TOPIC: (n_a, n_modes),
        bag.AGENT_BOXES_TOPIC: (n_a, 5),
    }
    for topic, shape in expected.items():
        if t[topic].shape != shape:
            raise _shape_error(path, stamp, topic, t[topic].shape,
                               f'{shape} (N_a = {n_a} from the motion tokens)')
        if not np.all(np.isfinite(t[topic])):
            raise bag.BagError(f'{path}: {topic} at stamp {stamp} holds NaN or Inf')
    trajectories = t[bag.AGENT_TRAJECTORIES_TOPIC].reshape(n_a, n_modes, n_steps, 2)
    return (plan, loss, np.array(waypoints, np.float32), np.array(trajectories, np.float32),
            np.array(t[bag.MODE_SCORES_TOPIC], np.float32),
            np.array(t[bag.AGENT_BOXES_TOPIC], np.float32))


def _incomplete_error(path, report, allow_truncated):
    """Return a BagError naming the first frame that lacks one of NEEDED_TOPICS."""
    stamps = {}
    for topic, _, _, msg in bag.iter_messages(path, NEEDED_TOPICS,
                                              allow_truncated=allow_truncated):
        stamps.setdefault(tokens.stamp_to_ns(msg.header.stamp), set()).add(topic)
    incomplete = sorted(s for s, topics in stamps.items() if len(topics) < len(NEEDED_TOPICS))
    first = incomplete[0] if incomplete else None
    missing = sorted(set(NEEDED_TOPICS) - stamps.get(first, set()))
    return bag.BagError(f'{path}: {report.incomplete_frames} frame(s) lack planner outputs, '
                        f'the first at stamp {first} has no {", ".join(missing)}; the baselines '
                        f'need all of {", ".join(NEEDED_TOPICS)} (as sim.generate records)')


def _runs_table(info, path):
    """Return (start_ns, end_ns, scene, scenario_type) arrays of a bag's runs table, by start."""
    text = info.custom_data.get(META_RUNS)
    if not text:
        return np.zeros(0, np.int64), np.zeros(0, np.int64), [], []
    try:
        runs = sorted(json.loads(text), key=lambda r: int(r['start_ns']))
        return (np.array([int(r['start_ns']) for r in runs], np.int64),
                np.array([int(r['end_ns']) for r in runs], np.int64),
                [str(r['scene']) for r in runs], [str(r['scenario_type']) for r in runs])
    except (ValueError, KeyError, TypeError) as exc:
        raise bag.BagError(f'{path}: custom_data {META_RUNS} is not a list of runs with '
                           f'start_ns, end_ns, scene and scenario_type ({exc})') from exc


def _scenes(info, path, stamp_ns, local_sequence):
    """Return (scene, scenario_type) string arrays of a bag's frames from its runs table."""
    starts, ends, run_scenes, run_types = _runs_table(info, path)
    scene = np.array([f'{Path(path).name}/seq{k}' for k in local_sequence], dtype=object)
    kind = np.full(stamp_ns.size, UNKNOWN_TYPE, dtype=object)
    run = np.searchsorted(starts, stamp_ns, side='right') - 1
    for i in np.flatnonzero(run >= 0):
        if stamp_ns[i] <= ends[run[i]]:
            scene[i], kind[i] = run_scenes[run[i]], run_types[run[i]]
    return scene.astype(str), kind.astype(str)


def load_planner_frames(bag_paths, allow_truncated=False,
                        sequence_gap_s=SEQUENCE_GAP_S) -> PlannerFrames:
    """Read the planner outputs of sim token bags, concatenated in the given order.

    Every frame must hold all of NEEDED_TOPICS; one that lacks any is a bag.BagError naming the
    bag and its stamp. A bag cut short is an error unless allow_truncated, which keeps the
    complete frames before the cut. Sequences are numbered as dataset.load_dataset numbers them.
    """
    columns = {k: [] for k in ('plan', 'loss', 'waypoints', 'trajectories', 'scores', 'boxes')}
    stamps, bag_ids, seqs, scenes, kinds = [], [], [], [], []
    d = n_modes = n_steps = None  # the same for every bag, as load_dataset insists
    seq_base = 0
    for b, path in enumerate(bag_paths):
        info = bag.read_info(path, allow_truncated=allow_truncated)
        d, n_modes = dataset.bag_geometry(info, path, d, n_modes)
        report = bag.ReadReport()
        bag_stamps = []
        for frame in bag.iter_frames(path, NEEDED_TOPICS, allow_truncated=allow_truncated,
                                     report=report):
            d = d if d is not None else frame.tensors[bag.PLAN_TOKEN_TOPIC].shape[-1]
            arrays = _frame_arrays(path, frame, d, n_modes, n_steps)
            n_steps = arrays[2].shape[0]
            for column, array in zip(columns.values(), arrays):
                column.append(array)
            bag_stamps.append(frame.stamp_ns)
        if report.incomplete_frames and not report.truncated:
            raise _incomplete_error(path, report, allow_truncated)
        bag_stamps = np.asarray(bag_stamps, dtype=np.int64)
        local = dataset.sequence_ids(bag_stamps, sequence_gap_s)
        scene, kind = _scenes(info, path, bag_stamps, local)
        stamps.append(bag_stamps)
        bag_ids.append(np.full(bag_stamps.size, b, dtype=np.int32))
        seqs.append(local + seq_base)
        seq_base += int(local.max()) + 1 if local.size else 0
        scenes.append(scene)
        kinds.append(kind)
    if not columns['plan']:
        raise bag.BagError(f'no complete planner frames in {", ".join(map(str, bag_paths))}')
    return PlannerFrames(
        stamp_ns=np.concatenate(stamps), plan_token=np.stack(columns['plan']).astype(np.float32),
        plan_waypoints=np.stack(columns['waypoints']), trajectories=columns['trajectories'],
        mode_scores=columns['scores'], agent_boxes=columns['boxes'],
        collision_loss=np.asarray(columns['loss'], dtype=np.float32),
        bag_index=np.concatenate(bag_ids), sequence=np.concatenate(seqs),
        scene=np.concatenate(scenes), scenario_type=np.concatenate(kinds),
        bag_paths=[str(Path(p)) for p in bag_paths])
