"""The fuzz properties of test/unit/test_fuzz.py at benchmark scale (10,000 cases each).

Runs the three hypothesis properties (motion tokens, plan token, damaged bags) with
RISKMONITOR_FUZZ_EXAMPLES cases each, not derandomized (fresh draws every run), and prints
per property the cases accepted and refused (by reason), the seconds it took and the CPU. Any
case that is neither accepted well formed nor refused in one line of the module's own error
fails the run with hypothesis' shrunk example.

    python benchmarks/bench_fuzz.py                  # 10,000 cases a property
    python benchmarks/bench_fuzz.py --examples 50000
"""
import argparse
import os
from pathlib import Path
import sys
import tempfile
import time

ROOT = Path(__file__).resolve().parents[1]


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--examples', type=int, default=10_000, help='cases a property')
    args = parser.parse_args()
    os.environ['RISKMONITOR_FUZZ_EXAMPLES'] = str(args.examples)  # read at the import below
    sys.path.insert(0, str(ROOT / 'benchmarks'))
    sys.path.insert(0, str(ROOT / 'test' / 'unit'))
    from bench_floor import cpu_line
    import test_fuzz

    print(f'CPU: {cpu_line()}')
    print(f'{args.examples} cases a property, hypothesis, not derandomized')
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)

        class Factory:
            def mktemp(self, name):
                path = tmp / name
                path.mkdir(exist_ok=True)
                return path
        bags = test_fuzz.test_damaged_bags_are_read_or_refused_in_one_line_naming_the_file
        runs = {
            'motion tokens':
                test_fuzz.test_motion_tokens_are_accepted_well_formed_or_refused_in_one_line,
            'plan token':
                test_fuzz.test_plan_tokens_are_accepted_well_formed_or_refused_in_one_line,
            'bag reading': lambda: bags(tmp, Factory()),
        }
        print(f'\n{"property":<14} {"cases":>7} {"seconds":>8}  outcomes')
        for name, run in runs.items():
            start = time.perf_counter()
            run()
            seconds = time.perf_counter() - start
            outcomes = {k[1]: v for k, v in test_fuzz.OUTCOMES.items() if k[0] == name}
            total = sum(outcomes.values())
            ranked = sorted(outcomes.items(), key=lambda kv: -kv[1])
            listed = ', '.join(f'{k} {v}' for k, v in ranked)
            print(f'{name:<14} {total:>7} {seconds:>8.1f}  {listed}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
