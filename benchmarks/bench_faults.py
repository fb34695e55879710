"""Faults injected against riskmonitor_node over real DDS, repeated, with what the node did.

The faults and what is measured are riskmonitor_bench.evaluation.faults' (the node's input,
the node itself) and recording_faults' (the recorder): this script runs each --repeat times
(10 by default) and writes the table as CSV and markdown, with the CPU. Columns: the time from
the fault to the node's first brake command (p50, max; '-' where no brake is due), the healthy
frames the node did not score, whether the node kept running, the /diagnostics counters the
fault added (rejected, unmatched half frames, pairing resets), and notes: the fault's own
figures (latencies, loss, what the bag kept).

Faults: the planner stalls 1.5 s; the planner dies between the two halves of a frame; wrong
encoding, step and size; NaN and Inf; too many agents; a 50 MB message; stamps jumping back and
forward; a burst at 10x the rate for 60 s; the CPU starved by busy processes; 20 % message
loss through a lossy best-effort relay; the node SIGKILLed and started again; the recorder
SIGKILLed; the disk full while recording (a tmpfs where this process may mount one, else a
file size limit).

    python benchmarks/bench_faults.py                      # full counts, out/faults.*
    python benchmarks/bench_faults.py --repeat 3 --burst-s 5 --out /tmp/faults
    python benchmarks/bench_faults.py --only 'disk full while recording' --repeat 2
"""
import argparse
import csv
import os
from pathlib import Path
import sys
import tempfile

from bench_floor import cpu_line
from tqdm import tqdm

from riskmonitor_ros.node_process import ros_env
from riskmonitor_ros.ros_context import pick_domain
from riskmonitor_bench.evaluation import faults, recording_faults

REPO = Path(__file__).resolve().parent.parent


def fault_runs(args):
    """Return {fault name: run(rig) -> Outcome} in the table's order."""
    runs = {name: (lambda rig, name=name: faults.run_injected(rig, name, args.repeat))
            for name in faults.INJECTED}
    runs['burst'] = lambda rig: faults.burst(rig, args.repeat, seconds=args.burst_s)
    runs['CPU starved'] = lambda rig: faults.starved(rig, args.repeat)
    runs['message loss'] = lambda rig: faults.lossy(rig, args.repeat)
    runs['node SIGKILL'] = lambda rig: faults.node_restart(rig, args.repeat)
    runs['recorder SIGKILL'] = lambda rig: recording_faults.recorder_killed(rig, args.repeat)
    runs['disk full while recording'] = lambda rig: recording_faults.disk_full(rig, args.repeat)
    return runs


def write_table(rows, out):
    """Write rows as OUT.csv and OUT.md; return the markdown."""
    out.parent.mkdir(parents=True, exist_ok=True)
    with open(out.with_suffix('.csv'), 'w', newline='') as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    lines = ['| ' + ' | '.join(rows[0]) + ' |', '|' + ' --- |' * len(rows[0])]
    lines += ['| ' + ' | '.join(str(v) for v in r.values()) + ' |' for r in rows]
    out.with_suffix('.md').write_text('\n'.join(lines) + '\n')
    return '\n'.join(lines)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0],
                                     formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    parser.add_argument('--repeat', type=int, default=10, help='repetitions of each fault')
    parser.add_argument('--burst-s', type=float, default=60.0, help='length of a burst')
    parser.add_argument('--only', nargs='+', default=None, metavar='FAULT',
                        help='run only these faults, by name (an unknown name lists them)')
    parser.add_argument('--out', type=Path, default=REPO / 'out' / 'faults',
                        help='write OUT.csv and OUT.md')
    args = parser.parse_args()
    runs = fault_runs(args)
    unknown = set(args.only or ()) - set(runs)
    if unknown:
        parser.error(f'unknown faults {sorted(unknown)}; known: {list(runs)}')
    domain = pick_domain(None)
    os.environ.update(ros_env(domain))
    print(f'CPU: {cpu_line()}')
    rows = []
    with tempfile.TemporaryDirectory() as tmp, faults.Rig(domain, Path(tmp)) as rig:
        for name in tqdm([n for n in runs if args.only is None or n in args.only],
                         desc='faults', unit='fault'):
            rows.append(runs[name](rig).row())
            tqdm.write(str(rows[-1]))
    print(write_table(rows, args.out))
    return 0


if __name__ == '__main__':
    sys.exit(main())
