"""Scaling of `score` and `sim generate` on a Ray cluster against the local worker processes.

In one run, on the same bags and the same runs, side by side:

- score: bags of N_a = 50 random tokens (bench_score.write_bag) scored by
  scoring_workers.score_bags, the verb's own path, with local workers 1 and 2 and on a local
  Ray cluster started here with 1 and then 2 CPUs (local with 1 worker is this process alone,
  which reads the next batch on a thread beside the model: up to two cores busy, where a Ray
  task of one CPU reads and scores by turns); frames/s, the ratio to the local path with
  the same number of workers, and the largest difference of a risk from the local one-worker
  run (fp32: to 1e-6, the same brake decisions);
- sim generate: closed-loop runs of the benchmark world (generate.imap_runs) the same way;
  runs/s and whether every tensor equals the local one-worker run's.

The cluster's start-up (ray.init) is timed apart, as it is paid once per command, not per bag.

    python benchmarks/bench_cluster.py                    # 4 bags of 1,000 frames, 16 runs
    python benchmarks/bench_cluster.py --bags 8 --frames 2000 --runs 16
    python benchmarks/bench_cluster.py --no-sim
"""
import argparse
from pathlib import Path
import sys
import tempfile
import time

import numpy as np
import ray
import torch

from bench_floor import cpu_line
from bench_score import D, N_MODES, write_bag
from riskmonitor_ros import brake, cluster, scoring_workers
from riskmonitor_ros.checkpoint import load_checkpoint, save_checkpoint
from riskmonitor_ros.model import build_model, ModelConfig


# cold: the first call (Ray's workers import torch and get the model or planner); warm: the
# second, whose rate is the table's; vs local: against the local path of as many workers.
ROW = '{:<6} {:>7} {:>10.1f} {:>7.2f} {:>7.2f} {:>9} {:>8.2f} {:>16} {:>7}'


def header(rate, check, extra):
    return ROW.replace('.1f', '').replace('.2f', '').format(
        'path', 'workers', 'start-up s', 'cold s', 'warm s', rate, 'vs local', check, extra)


def local(workers):
    return workers


def on_ray(cpus):
    """Return (a RayCluster of `cpus` CPUs on this machine, its start-up seconds)."""
    if ray.is_initialized():
        ray.shutdown()
    start = time.perf_counter()
    ray.init(num_cpus=cpus, include_dashboard=False, log_to_driver=False,
             object_store_memory=500 * 2**20)
    here = cluster.RayCluster(cluster.AUTO)
    return here, time.perf_counter() - start


def score(model, paths, workers):
    """Return (seconds, BagScores list) of scoring the bags with the verb's defaults."""
    settings = brake.BrakeSettings(threshold=0.5)
    start = time.perf_counter()
    results = scoring_workers.score_bags(model, paths, settings, 64, 'fp32', workers=workers)
    return time.perf_counter() - start, results


def run_sim(specs, workers):
    """Return (seconds, [(meta, frame tensors)]) of closed-loop runs of the benchmark world."""
    from riskmonitor_bench import resources
    from riskmonitor_bench.sim import generate
    from riskmonitor_bench.sim.perception import PerceptionConfig

    start = time.perf_counter()
    out = list(generate.imap_runs(specs, resources.PLANNER_PATH, workers, PerceptionConfig()))
    return time.perf_counter() - start, out


def same_runs(a, b):
    return len(a) == len(b) and all(
        ma == mb and len(fa) == len(fb) and all(
            all(np.array_equal(x[k], y[k]) for k in x) for x, y in zip(fa, fb))
        for (ma, fa), (mb, fb) in zip(a, b))


def score_table(args, configs):
    """Print the score table: every configuration on the same bags of random tokens."""
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        torch.manual_seed(0)
        save_checkpoint(tmp / 'rm.safetensors',
                        build_model(ModelConfig(d=D, n_modes=N_MODES, n_members=4)).eval(), 0.5)
        model, _ = load_checkpoint(tmp / 'rm.safetensors')
        paths = []
        for i in range(args.bags):
            paths.append(tmp / f'bag{i}')
            write_bag(paths[-1], args.frames, seed=i)
        frames = args.bags * args.frames
        print(f'\nscore: {args.bags} bags x {args.frames} frames, N_a 50, d {D}, 4 members, '
              'fp32, one torch thread a worker')
        print(header('frames/s', 'max |risk diff|', 'brakes'))

        def compare(reference, results):
            diff = max(float(np.abs(a.risk - b.risk).max()) for a, b in zip(reference, results))
            brakes = all(np.array_equal(a.brake, b.brake) for a, b in zip(reference, results))
            return f'{diff:.1e}', 'same' if brakes else 'DIFFER'
        table(configs, lambda workers: score(model, paths, workers), frames, '{:.0f}', compare)


def sim_table(args, configs):
    """Print the sim generate table: every configuration on the same runs."""
    from riskmonitor_bench.sim import generate

    specs = generate.run_specs('val', args.set_name, args.runs, 0)
    print(f'\nsim generate: {args.runs} closed-loop runs (val, {args.set_name}), ideal '
          'perception')
    print(header('runs/s', 'same tensors', ''))
    table(configs, lambda workers: run_sim(specs, workers), args.runs, '{:.2f}',
          lambda reference, runs: ('yes' if same_runs(reference, runs) else 'NO', ''))


def table(configs, work, count, rate_format, compare):
    """Print a row per configuration: work(workers) run cold, then warm (the rate's), and
    compare(first configuration's results, these) as the last two columns."""
    rates, reference = {}, None
    for kind, n, make in configs:
        workers, startup = (make(n), 0.0) if kind == 'local' else make(n)
        cold, _ = work(workers)
        seconds, results = work(workers)
        rates[kind, n] = count / seconds
        reference = results if reference is None else reference
        print(ROW.format(kind, n, startup, cold, seconds, rate_format.format(rates[kind, n]),
                         rates[kind, n] / rates['local', n], *compare(reference, results)))


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--bags', type=int, default=4, help='bags to score')
    parser.add_argument('--frames', type=int, default=1000, help='frames a bag')
    parser.add_argument('--runs', type=int, default=16, help='closed-loop runs of sim generate')
    parser.add_argument('--set', dest='set_name', default='nominal',
                        help='scenario set of the runs (nominal: the longest runs)')
    parser.add_argument('--no-sim', action='store_true', help='score only')
    parser.add_argument('--no-score', action='store_true', help='sim generate only')
    args = parser.parse_args()
    torch.set_num_threads(1)
    print(f'CPU: {cpu_line()}')
    configs = [('local', 1, local), ('local', 2, local), ('ray', 1, on_ray), ('ray', 2, on_ray)]
    if not args.no_score:
        score_table(args, configs)
    if not args.no_sim:
        sim_table(args, configs)
    if ray.is_initialized():
        ray.shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
