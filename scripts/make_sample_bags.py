"""Regenerate the sample bags in bags/ from the shipped planner (deterministic under the seed).

    python scripts/make_sample_bags.py

The same step as the end of `riskmonitor sim regenerate`: closed-loop runs of every scenario
type, train scenes in sample_train and test scenes in sample_test, at most 4 agents a frame.
"""
from pathlib import Path

from riskmonitor_bench.sim import pipeline

BAGS = Path(__file__).resolve().parent.parent / 'bags'


def main():
    for name, summary in pipeline.write_samples(BAGS).items():
        print(f'{summary["path"]}: {summary["frames"]} frames, {summary["runs"]} runs, '
              f'{summary["collision_frames"]} collision frames')


if __name__ == '__main__':
    main()
