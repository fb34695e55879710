"""Time ensemble training at the issue's size: 30,000 frames, N_a = 50, N_m = 6, d = 256.

Prints wall time and frames per second for each precision asked for, side by side in one run.
The tokens are random (their values do not change the cost); 10 % are collision frames, so each
of the 4 bags holds all 3,000 positives and a quarter of the 27,000 negatives.

    python benchmarks/bench_train.py                       # the full 20 epochs, bf16
    python benchmarks/bench_train.py --epochs 1 --precision bf16 fp32
"""
import argparse
import time

import numpy as np
import torch

from riskmonitor_ros.dataset import TokenDataset
from riskmonitor_ros.model import ModelConfig
from riskmonitor_ros.inference import PRECISIONS, resolve_precision
from riskmonitor_ros.training import train_ensemble, TrainSettings


def make_dataset(frames, agents, n_modes, d, positive_rate, bf16, seed=0):
    """Return an in-memory TokenDataset of random tokens with exactly `agents` per frame."""
    rng = np.random.default_rng(seed)
    pool = rng.normal(size=(4096, n_modes, d)).astype(np.float32)
    rows = rng.integers(0, pool.shape[0], frames * agents)
    motion = pool[rows]
    if bf16:
        motion = torch.from_numpy(motion).to(torch.bfloat16).view(torch.int16).numpy()
    labels = rng.uniform(size=frames) < positive_rate
    return TokenDataset(
        plan_token=rng.normal(size=(frames, d)).astype(np.float32),
        motion_tokens=motion,
        offsets=np.arange(frames + 1, dtype=np.int64) * agents,
        collision_loss=labels.astype(np.float32),
        stamp_ns=np.arange(frames, dtype=np.int64) * 100_000_000,
        bag_index=np.zeros(frames, np.int32),
        sequence=np.arange(frames) // 100,
    )


def main():
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--frames', type=int, default=30_000)
    parser.add_argument('--agents', type=int, default=50)
    parser.add_argument('--members', type=int, default=4)
    parser.add_argument('--epochs', type=int, default=20)
    parser.add_argument('--precision', nargs='+', default=['auto'],
                        choices=PRECISIONS)
    parser.add_argument('--threads', type=int, default=torch.get_num_threads())
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    print(f'{args.frames} frames, N_a {args.agents}, {args.members} members, {args.epochs} '
          f'epochs, {args.threads} threads, torch {torch.__version__}')
    for precision in args.precision:
        precision = resolve_precision(precision, 'cpu')
        data = make_dataset(args.frames, args.agents, 6, 256, 0.1, precision == 'bf16')
        cfg = ModelConfig(n_members=args.members)
        settings = TrainSettings(epochs=args.epochs, precision=precision)
        start = time.perf_counter()
        _, log = train_ensemble(data, np.arange(len(data)), cfg, settings)
        seconds = time.perf_counter() - start
        member_frames = sum(log['subset_sizes']) * args.epochs
        print(f'{precision}: {seconds:7.1f} s total ({seconds / 60:.1f} min), '
              f'{member_frames / seconds:6.0f} member-frames/s, '
              f'{len(data) * args.epochs / seconds:6.0f} dataset-frames/s, '
              f'final loss {log["epochs"][-1]["loss"]:.4f}')
        del data


if __name__ == '__main__':
    main()
