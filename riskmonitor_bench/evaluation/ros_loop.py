"""RiskMonitor in the closed loop through real ROS topics, and its agreement with the fast path.

`run_ros_closed_loop` drives the same runs as `closed_loop.run_closed_loop` (the seeds of
`generate.run_specs`), one after another in this process, with `sim.ros_brake.RosBrakeSource`
as the brake: the simulator publishes the planner's tokens, a `riskmonitor_node` subprocess
publishes the brake, the simulator applies it on the next control step. `compare_decisions`
checks that the in-process RiskMonitorPolicy takes the same decisions, which is what lets the
bulk of the runs use it. ROS is imported only by run_ros_closed_loop.
"""
import time

import numpy as np
import torch
from tqdm import tqdm

from riskmonitor_ros.ros_context import pick_domain
from riskmonitor_bench.evaluation.closed_loop import Probe, run_record
from riskmonitor_bench.sim import scenarios
from riskmonitor_bench.sim.episode import run_episode
from riskmonitor_bench.sim.perception import perception_profile
from riskmonitor_bench.sim.generate import run_specs
from riskmonitor_bench.resources import DEFAULT_CHECKPOINT, DEFAULT_PERCEPTION, DEFAULT_PLANNER
from riskmonitor_bench.sim.planner import load_planner

POLICY = 'riskmonitor_ros'  # the records' policy name, beside closed_loop's 'riskmonitor'
COUNTERS_WAIT_S = 3.0  # the node's /diagnostics come at 1 Hz


def run_ros_closed_loop(split, set_name, runs_per_scene, checkpoint=None, threshold=None,
                        planner_path=None, seed=0, domain_id=None, progress=True,
                        status_timeout_s=None, scenes=None, perception=None):
    """Run every scene of a split's set `runs_per_scene` times with riskmonitor_node braking.

    Same runs, order and record fields as closed_loop.run_closed_loop (policy 'riskmonitor_ros';
    plus the frames' stamps and publish-to-status round trips, ms). checkpoint and planner_path
    default to the bundled ones (the planner of the checkpoint's world,
    resources.DEFAULT_PLANNER), threshold None is the checkpoint's, domain_id None is
    $ROS_DOMAIN_ID or a random one (ros_context.pick_domain);
    `scenes` (names) keeps only those scenes' runs, with the seeds they have in the whole set;
    perception (default the checkpoint's world, resources.DEFAULT_PERCEPTION) is the
    PerceptionConfig of every run. Raises RuntimeError when
    the node fails, faults or does not answer a frame.
    """
    from riskmonitor_bench.sim.ros_brake import node_process, RosBrakeSource, STATUS_TIMEOUT_S

    n_scenes = len(scenarios.select(split, scenarios.set_kinds(set_name)))
    specs = run_specs(split, set_name, runs_per_scene * n_scenes, seed)
    if scenes is not None:
        unknown = set(scenes) - {name for _, name, _ in specs}
        if unknown:
            raise ValueError(f'scenes {sorted(unknown)} are not in {split} {set_name}')
        specs = [spec for spec in specs if spec[1] in scenes]
    domain_id = pick_domain(domain_id)
    checkpoint = checkpoint or DEFAULT_CHECKPOINT
    perception = perception or perception_profile(DEFAULT_PERCEPTION)
    previous_threads = torch.get_num_threads()
    torch.set_num_threads(1)  # as closed_loop's workers: the planner computes the same tokens
    records = []
    try:
        model = load_planner(planner_path or DEFAULT_PLANNER)[0]
        with node_process(checkpoint, domain_id, threshold=threshold) as node, \
                RosBrakeSource(domain_id, node=node,
                               timeout_s=status_timeout_s or STATUS_TIMEOUT_S) as source:
            source.wait_for_node()
            bar = tqdm(specs, desc=f'{split}_{set_name} over ROS', unit='run',
                       disable=not progress)
            for index, scene_name, run_seed in bar:
                records.append(_run_one(index, scenarios.scene(scene_name), run_seed, model,
                                        source, perception))
                bar.set_postfix(frames=sum(r['frames'] for r in records),
                                collided=sum(r['collided'] for r in records))
            _check_node_counted(source, sum(r['frames'] for r in records))
    finally:
        torch.set_num_threads(previous_threads)
    return records


def _run_one(index, scene, seed, model, source, perception):
    """Run one episode braked by the node; return its record with the node's histories."""
    probe = Probe(source)
    source.reset()
    start = time.perf_counter()
    run = run_episode(scene, seed, model, brake_source=probe,
                      perception_cfg=perception)
    record = run_record(POLICY, index, run, probe, time.perf_counter() - start)
    record.update(risks=list(source.risks), brakes=list(source.brakes),
                  stamps_ns=list(source.stamps_ns), round_trip_ms=list(source.round_trip_ms))
    return record


def _check_node_counted(source, frames):
    """Raise RuntimeError unless the node's diagnostics count exactly our frames, none refused."""
    deadline = time.monotonic() + COUNTERS_WAIT_S
    while source.node_counters.get('frames') != str(frames) and time.monotonic() < deadline:
        source.executor.spin_once(timeout_sec=0.05)
    c = source.node_counters
    if c.get('frames') != str(frames) or c.get('rejected') != '0':
        raise RuntimeError(f'riskmonitor_node counted {c.get("frames")} frames and rejected '
                           f'{c.get("rejected")} messages; the loop sent {frames} frames '
                           '(another publisher on the ROS domain?)')


def compare_decisions(ros_records, inprocess_records, details=False):
    """Return how the ROS path's decisions compare with the in-process path's on the same runs.

    Runs are matched by (scene, seed); of closed_loop's records only the 'riskmonitor' policy's
    count. Frames are compared up to the shorter run of a pair (after a differing decision the
    runs part ways). All values are numbers (a report table row): runs, frames,
    brake_decisions_differ, max_risk_diff, runs_outcome_differs (collided differs),
    runs_length_differs, unmatched_runs (either side's runs without a partner). With `details`,
    also the lists first_differences ((scene, seed, frame) of each run's first differing
    decision), outcome_differs and length_differs ((scene, seed)).
    """
    def by_run(records):
        return {(r['scene'], r['seed']): r for r in records
                if r.get('policy', POLICY) in ('riskmonitor', POLICY)}

    ros, ref = by_run(ros_records), by_run(inprocess_records)
    common = [key for key in ros if key in ref]
    frames = differ_count = 0
    max_diff = 0.0
    first, outcome, length = [], [], []
    for key in common:
        a, b = ros[key], ref[key]
        n = min(len(a['brakes']), len(b['brakes']))
        differ = np.flatnonzero(np.asarray(a['brakes'][:n]) != np.asarray(b['brakes'][:n]))
        frames += n
        differ_count += int(differ.size)
        if differ.size:
            first.append((*key, int(differ[0])))
        if n:
            diff = np.abs(np.asarray(a['risks'][:n]) - np.asarray(b['risks'][:n]))
            max_diff = max(max_diff, float(diff.max()))
        if a['collided'] != b['collided']:
            outcome.append(key)
        if a['frames'] != b['frames']:
            length.append(key)
    result = {'runs': len(common), 'frames': frames, 'brake_decisions_differ': differ_count,
              'max_risk_diff': max_diff, 'runs_outcome_differs': len(outcome),
              'runs_length_differs': len(length), 'unmatched_runs': len(set(ros) ^ set(ref))}
    if details:
        result.update(first_differences=first, outcome_differs=outcome, length_differs=length)
    return result
