"""The demo: the node, the bundled sample bags replayed through it over ROS, and a report.

The whole chain a user runs: `riskmonitor_node` in its own process with the bundled checkpoint,
the sample bags played onto the planner topics (`replay.Player`, the bytes as recorded), the
node's per-frame ~/status collected here, then detection quality against the bags' labels, the
node's latency, and the plots of `riskmonitor score`. `run_demo` returns the report; the
`riskmonitor demo` verb prints it. With a checkpoint's fused monitor, the bags' geometry topics
are played onto the node's too, and the node's fused risks and `inputs` are compared with
offline scoring's (fused_scoring).
"""
import json
from pathlib import Path
import threading
import time

import numpy as np
from tqdm import tqdm

from riskmonitor_ros import (bag, bag_scoring, dataset, fused_scoring, metrics, resources,
                             score_report)
from riskmonitor_ros.brake import with_threshold
from riskmonitor_ros.checkpoint import load_checkpoint
from riskmonitor_ros.inference import resolve_precision
from riskmonitor_ros.node_process import NodeProcess
from riskmonitor_ros.ros_context import pick_domain, ros_session

QUEUE_DEPTH = 200  # deep queues: the demo wants every frame scored, even on a busy machine
STATUS_QUEUE_DEPTH = 1000
# Largest risk difference between the node (one frame a pass, its ~/status risk exact to
# float32) and offline scoring (batches of 64, zero-padded) that counts as agreement: the same
# folded and calibrated model, so only the rounding of GEMMs of other shapes differs. With the
# bundled checkpoint on the sample bags' 778 frames: 7.2e-7 in fp32, 1.8e-7 in emulated bf16
# (a CPU without native bf16). Native bf16 kernels chosen by shape can round an activation one
# bf16 step the other way (2e-4 on one of 663 frames, measured before folding and calibration),
# and the calibration map's steepest segment can multiply that a few times.
RISK_TOLERANCE = {'fp32': 1e-6, 'bf16': 2e-3}
STATUS_TOPIC, DIAGNOSTICS_TOPIC = '/riskmonitor/status', '/diagnostics'
# The node's geometry_wait_s in the demo: a frame's geometry comes right after its tokens, but a
# busy machine may delay it past the node's default 0.1 s, and the frame would then be scored
# by the tokens alone, unlike offline. A wait costs nothing while the geometry comes.
GEOMETRY_WAIT_S = 2.0


class _Collector:
    """Keep the node's per-frame status messages, keyed by frame stamp."""

    def __init__(self):
        self.frames = {}  # (bag index, stamp_ns) -> {key: value}
        self.current = 0  # the bag being played
        self.node_counters = {}  # the node's last /diagnostics values
        self.diagnostics = 0  # the node's /diagnostics messages so far
        self.lock = threading.Lock()

    def on_diagnostics(self, msg):
        status = msg.status[0]
        if status.name.endswith(': monitor'):
            self.node_counters = {kv.key: kv.value for kv in status.values}
            self.diagnostics += 1

    def on_status(self, msg):
        status = msg.status[0]
        values = {kv.key: kv.value for kv in status.values}
        if 'risk' not in values:  # a fault status (stale or invalid input)
            return
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        with self.lock:
            self.frames[(self.current, stamp)] = values

    def wait_for_counters(self, frames, timeout_s):
        """Wait until the node's /diagnostics count `frames` or more scored frames (timeout_s)."""
        deadline = time.monotonic() + timeout_s
        while (time.monotonic() < deadline
               and int(self.node_counters.get('frames', 0)) < frames):
            time.sleep(0.05)

    def wait_for_diagnostics(self, count, timeout_s):
        """Wait until `count` more of the node's /diagnostics have arrived (timeout_s)."""
        target = self.diagnostics + count
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline and self.diagnostics < target:
            time.sleep(0.05)

    def wait_for(self, bag_index, count, timeout_s):
        """Wait until `count` frames of a bag have arrived, or timeout_s."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            with self.lock:
                if sum(k[0] == bag_index for k in self.frames) >= count:
                    return
            time.sleep(0.05)


def _node_results(paths, collected, reference, horizons_s=()):
    """Return BagScores built from what the node published, aligned to the bags.

    horizons_s: the checkpoint's time-to-collision horizons, read from each frame's status.
    Returns (BagScores per bag, frames the node did not score, frames it warned on).
    """
    results, missing, warnings = [], 0, 0
    for i, (path, ref) in enumerate(zip(paths, reference)):
        rows = [collected.get((i, int(s))) for s in ref.stamp_ns]
        missing += sum(r is None for r in rows)
        keep = np.array([r is not None for r in rows])
        rows = [r for r in rows if r is not None]
        n_members = sum(k.startswith('member_') for k in rows[0]) if rows else 0
        fused = ref.fused is not None  # the node's status says what scored each frame
        results.append(bag_scoring.BagScores(
            path, ref.stamp_ns[keep], ref.sequence[keep], ref.n_agents[keep],
            ref.collision_loss[keep],
            np.array([float(r['risk']) for r in rows], np.float32),
            np.array([[float(r[f'member_{i}_risk']) for r in rows] for i in range(n_members)],
                     np.float32).reshape(n_members, len(rows)),
            np.array([r['brake'] == 'true' for r in rows]), ref.report,
            horizon_risk=np.array([[float(r[f'risk_within_{h:g}s']) for r in rows]
                                   for h in horizons_s], np.float32).reshape(-1, len(rows)),
            token_risk=np.array([float(r['token_risk']) for r in rows], np.float32)
            if fused else None,
            fused=np.array([r['inputs'] == fused_scoring.FUSED for r in rows], bool)
            if fused else None))
        warnings += sum(r.get('warning') == 'true' for r in rows)
    return results, missing, warnings


def horizon_summary(results, reference, paths, model):
    """Return the node's time-to-collision horizons: AUROC per horizon, node vs offline.

    One entry per horizon: frames with a collision within it (labels from the bags' per-step
    collision losses), the AUROC of the node's risk_within_<h>s, and the largest difference from
    offline scoring's. Empty for a checkpoint without horizons.
    """
    cfg = model.cfg
    if not cfg.horizon_steps:
        return []
    risks, offline, labels = [], [], []
    for path, r, ref in zip(paths, results, reference):
        data = dataset.load_dataset([path], d=cfg.d, n_modes=cfg.n_modes)
        row = {int(s): i for i, s in enumerate(data.stamp_ns)}
        index = np.array([row[int(s)] for s in r.stamp_ns], dtype=np.int64)
        if not data.has_loss_steps[index].all():  # a bag without per-step losses: no labels
            labels = None
        elif labels is not None:
            labels.append(dataset.horizon_labels(data, cfg.horizon_steps, index))
        risks.append(r.horizon_risk)
        offline.append(ref.horizon_risk[:, np.isin(ref.stamp_ns, r.stamp_ns)])
    risks, offline = np.concatenate(risks, axis=1), np.concatenate(offline, axis=1)
    out = []
    for j, h in enumerate(cfg.horizon_s):
        y = None if labels is None else np.concatenate(labels, axis=0)[:, j]
        out.append({'seconds': h, 'frames': int(risks.shape[1]),
                    'positives': None if y is None else int(y.sum()),
                    'auroc': (metrics.auroc(y, risks[j]) if y is not None
                              and 0 < y.sum() < y.size else None),
                    'max_abs_diff_node_vs_offline': float(np.max(np.abs(risks[j] - offline[j]),
                                                                 initial=0.0))})
    return out


def _play(paths, reference, node_proc, rate, progress, geometry_topics=()):
    """Play the bags onto the node's topics one by one; return the collector.

    geometry_topics: the bags' geometry topics the node subscribes to (a fused monitor).
    """
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    from riskmonitor_ros.replay import Player, PlaySettings

    node = Node('riskmonitor_demo')
    collector = _Collector()
    # Deep: on a busy machine this process may fall behind the node's statuses for a while.
    node.create_subscription(DiagnosticArray, STATUS_TOPIC, collector.on_status,
                             STATUS_QUEUE_DEPTH)
    node.create_subscription(DiagnosticArray, DIAGNOSTICS_TOPIC, collector.on_diagnostics, 10)
    inputs = (bag.PLAN_TOKEN_TOPIC, bag.MOTION_TOKENS_TOPIC, *geometry_topics)
    player = Player(node, PlaySettings(rate=rate, qos_overrides={
        t: {'depth': QUEUE_DEPTH} for t in inputs}))
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    try:
        infos = [bag.read_info(p) for p in paths]
        player.advertise(infos, 0.5, wait_for=inputs, timeout_s=60)
        _check_alive(node_proc)
        deadline = time.monotonic() + 30
        while node.count_publishers(STATUS_TOPIC) == 0 and time.monotonic() < deadline:
            time.sleep(0.05)
        if geometry_topics:  # the node looks for geometry publishers at each 1 Hz diagnostics
            collector.wait_for_diagnostics(2, timeout_s=30)
        total = sum(sum(i.message_counts.values()) for i in infos)
        with tqdm(total=total, unit='msg', desc='replay', disable=not progress) as bar:
            # One bag at a time: bags may reuse stamps, and a frame is known by its stamp.
            scored = 0  # frames of the bags played so far
            for i, (path, ref) in enumerate(zip(paths, reference)):
                collector.current = i
                player.play([path], bar)
                scored += ref.stamp_ns.size
                # The node's own count first, so that no late status of this bag is taken
                # for the next one's; then this bag's statuses here.
                collector.wait_for_counters(scored, timeout_s=30)
                collector.wait_for(i, ref.stamp_ns.size, timeout_s=10)
                _check_alive(node_proc)
    finally:
        player.stop()
        executor.shutdown()
        spinner.join(timeout=5)  # a spin thread alive at exit aborts the process in rclpy's C++
        node.destroy_node()
    return collector


def _check_alive(node_proc):
    if node_proc.exited() is not None:
        raise RuntimeError(f'the node exited with code {node_proc.exited()}')


def run_demo(out, bags=None, checkpoint=None, rate=32.0, domain_id=None, progress=True,
             log=print):
    """Run the demo into directory `out`; return its report (also out/report.json).

    The report's 'failure' is None when every link held: every frame scored by the node, the
    node's risks equal to offline scoring's within RISK_TOLERANCE and the same brake decisions.
    """
    started = time.monotonic()
    out = Path(out)
    paths = [Path(p) for p in (bags or resources.sample_bags())]
    checkpoint = checkpoint or resources.default_checkpoint()
    model, record = load_checkpoint(checkpoint)  # fails here, clearly, before any process
    domain = pick_domain(domain_id)
    out.mkdir(parents=True, exist_ok=True)
    log(f'demo: {len(paths)} bags, checkpoint {Path(checkpoint).name} '
        f'({record.config.model} x{record.config.n_members}), ROS domain {domain}')
    # The reference pass gives stamps, labels and sequences of every frame, and the offline
    # risks at the node's precision, to compare the node's with. The node is given that
    # precision: its own 'auto' picks by a timing at start-up, which offline scoring cannot know.
    # A fused monitor fuses what has geometry, node and offline alike (geometry_inputs auto).
    settings = with_threshold(record.threshold)
    precision = resolve_precision('auto', 'cpu')
    geometry = (None if record.fusion is None else
                fused_scoring.GeometryInputs(record.fusion, record.config.n_modes))
    reference = [bag_scoring.score_bag(model, p, settings, precision=precision,
                                       geometry=geometry) for p in paths]
    expected = sum(r.stamp_ns.size for r in reference)
    report = {'frames_played': expected, 'domain_id': domain, 'precision': precision,
              'risk_tolerance': RISK_TOLERANCE[precision], 'node_log': str(out / 'node.log'),
              'failure': None}
    params = {'checkpoint': str(checkpoint), 'qos_depth': QUEUE_DEPTH, 'precision': precision}
    remaps = {'plan_token': bag.PLAN_TOKEN_TOPIC, 'motion_tokens': bag.MOTION_TOKENS_TOPIC}
    played = set().union(*(bag.read_info(p).topics for p in paths))
    geometry_topics = ()
    if geometry is not None:
        params['geometry_wait_s'] = GEOMETRY_WAIT_S
        remaps.update(fused_scoring.TOPICS)  # the node's geometry topics, kind -> bag topic
        geometry_topics = tuple(t for t in fused_scoring.TOPICS.values() if t in played)
    node_proc = NodeProcess(domain, params=params, remaps=remaps, log_path=out / 'node.log')
    try:
        with ros_session(domain):
            collector = _play(paths, reference, node_proc, rate, progress, geometry_topics)
    except (RuntimeError, bag.BagError) as exc:
        report['failure'] = str(exc)
        return report
    finally:
        node_proc.stop()

    results, missing, warnings = _node_results(paths, collector.frames, reference,
                                               record.config.horizon_s)
    horizons = horizon_summary(results, reference, paths, model)
    latency = np.array([float(v['latency_ms']) for v in collector.frames.values()] or [np.nan])
    summary = bag_scoring.summarize(results)
    # The node and offline scoring share the model and the brake policy: they must agree.
    agree = max((float(np.max(np.abs(r.risk - ref.risk[np.isin(ref.stamp_ns, r.stamp_ns)])))
                 for r, ref in zip(results, reference) if r.risk.size), default=0.0)
    agree = max([agree] + [h['max_abs_diff_node_vs_offline'] for h in horizons])
    brake_mismatch = sum(int(np.sum(r.brake != ref.brake[np.isin(ref.stamp_ns, r.stamp_ns)]))
                         for r, ref in zip(results, reference))
    inputs_mismatch = 0
    if geometry is not None:  # the same frames fused, and the same token risks beneath
        inputs_mismatch = sum(int(np.sum(r.fused != ref.fused[np.isin(ref.stamp_ns, r.stamp_ns)]))
                              for r, ref in zip(results, reference))
        agree = max([agree] + [float(np.max(np.abs(
            r.token_risk - ref.token_risk[np.isin(ref.stamp_ns, r.stamp_ns)]), initial=0.0))
            for r, ref in zip(results, reference)])
    names = score_report.bag_names(results)
    fused_threshold = None if geometry is None else geometry.threshold
    plot_paths = score_report.write_plots(results, names, summary, settings, out,
                                          fused_threshold)
    bag_scoring.write_csv(results, out / 'frames.csv', horizons_s=record.config.horizon_s)
    report.update({
        'frames_scored_by_node': len(collector.frames), 'frames_missing': missing,
        'latency_ms': {'p50': float(np.percentile(latency, 50)),
                       'p99': float(np.percentile(latency, 99))},
        'max_abs_diff_node_vs_offline': agree, 'brake_mismatches': brake_mismatch,
        'node_counters': collector.node_counters, 'summary': summary['all'],
        'horizons': horizons,
        'warning_frames': int(warnings),
        'table': score_report.format_table(summary, names),
        'inputs': None if geometry is None else {
            **summary['all']['inputs'], 'mismatches': inputs_mismatch,
            'fused_threshold': fused_threshold,
            'line': score_report.format_inputs(summary, names, fused_threshold)},
        'plots': [str(p) for p in plot_paths], 'seconds': time.monotonic() - started})
    if missing or agree > RISK_TOLERANCE[precision] or brake_mismatch or inputs_mismatch:
        report['failure'] = (f'{missing} frames not scored by the node, risk difference '
                             f'{agree:.1e} (tolerance {RISK_TOLERANCE[precision]:.0e}), '
                             f'{brake_mismatch} brake decisions differ'
                             + (f', {inputs_mismatch} frames fused by one and not the other'
                                if inputs_mismatch else ''))
    (out / 'report.json').write_text(json.dumps(report, indent=2) + '\n')
    return report


def format_report(report):
    """Return the lines a person reads of a demo report that ran to the end."""
    overall, c = report['summary'], report['node_counters']
    lines = [report['table'],
             f'frames: {report["frames_played"]} played, {report["frames_scored_by_node"]} '
             f'scored by the node, {report["frames_missing"]} missing; node counters: frames '
             f'{c.get("frames")}, unmatched {c.get("unmatched")}, late {c.get("late")}, resets '
             f'{c.get("resets")}, rejected {c.get("rejected")}',
             f'brake events: {overall["brake_events"]} ({overall["alarms"]} frames braked), '
             f'{report.get("warning_frames", 0)} frames warned']
    if report.get('inputs'):
        lines.append(f'{report["inputs"]["line"]}; node vs offline: '
                     f'{report["inputs"]["mismatches"]} frames fused by one and not the other')
    for h in report.get('horizons') or []:
        seen = ('no per-step labels' if h['positives'] is None
                else f'{h["positives"]} of {h["frames"]} frames')
        auroc = '' if h['auroc'] is None else f', AUROC {100 * h["auroc"]:.1f} %'
        lines.append(f'collision within {h["seconds"]:g} s ({seen}): the node\'s '
                     f'risk_within_{h["seconds"]:g}s{auroc}, node vs offline max |diff| '
                     f'{h["max_abs_diff_node_vs_offline"]:.1e}')
    if 'auroc' in overall.get('metrics', {}):
        m = overall['metrics']
        lines.append(f'detection vs labels: AUROC {100 * m["auroc"]:.1f} %, AP '
                     f'{100 * m["ap"]:.1f} %, Pr50 {100 * m["pr50"]:.1f} %, collision frames '
                     f'{overall["collision_frames"]} of {overall["labelled_frames"]}')
        if 'brake_recall' in overall:
            lines.append(f'brake: {100 * overall["brake_recall"]:.1f} % of collision frames '
                         f'braked, {100 * overall.get("brake_precision", 0.0):.1f} % of braked '
                         'frames collide')
    lines.append(f'node latency (receipt to publish): p50 {report["latency_ms"]["p50"]:.2f} ms, '
                 f'p99 {report["latency_ms"]["p99"]:.2f} ms; node vs offline '
                 f'({report["precision"]}): '
                 f'risk max |diff| {report["max_abs_diff_node_vs_offline"]:.1e} (tolerance '
                 f'{report["risk_tolerance"]:.0e}), {report["brake_mismatches"]} brake decisions '
                 'differ')
    lines.append(f'plots: {", ".join(report["plots"])}')
    return '\n'.join(lines)
