"""Time token-bag generation of the benchmark world and project it to 30,000 frames.

    python benchmarks/bench_sim.py [--runs 120] [--workers 2] [--full]

Generates closed-loop runs of the train scenes (critical and nominal alternately, as the
regeneration does) with the shipped planner and prints frames/s and the projected time for
30,000 frames; --full generates a full-size set (about 28,000 frames) instead.
"""
import argparse
import json
import tempfile
import time

from riskmonitor_bench import resources
from riskmonitor_bench.sim import generate

TARGET_FRAMES = 30_000


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0],
                                     formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    parser.add_argument('--runs', type=int, default=120, help='runs per set (critical, nominal)')
    parser.add_argument('--workers', type=int, default=2, help='worker processes')
    parser.add_argument('--full', action='store_true',
                        help='generate a full-size set (1,660 runs, about 28,000 frames)')
    args = parser.parse_args(argv)
    runs = {'critical': args.runs, 'nominal': args.runs}
    if args.full:  # the regeneration's mix: about 12 frames per critical run, 30 per nominal
        runs = {'critical': 1100, 'nominal': 560}
    frames, start = 0, time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        for set_name, n in runs.items():
            summary = generate.generate_bag(f'{tmp}/{set_name}', 'train', set_name, n,
                                            resources.PLANNER_PATH, workers=args.workers)
            frames += summary['frames']
    seconds = time.perf_counter() - start
    rate = frames / seconds
    print(json.dumps({'frames': frames, 'seconds': round(seconds, 1),
                      'frames_per_s': round(rate, 1), 'workers': args.workers,
                      'projected_30000_frames_min': round(TARGET_FRAMES / rate / 60, 1)}))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
