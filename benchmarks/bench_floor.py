"""The monitor against this machine's floors: every speed figure as a ratio measured in one run.

For each backend and precision the node can run (torch fp32 / bf16, bf16 only where the CPU
has it natively unless --emulated-bf16; ONNX Runtime fp32 / int8), on one thread, with the
checkpoint given (default: the bundled one):

- model: `RiskScorer.score_all` (what the node calls per frame) at N_a 0, 1, 4, 50, 300, beside
  the GEMM floor of the same run: x @ W, x (N_a, N_m d), W (N_m d, E H), the fuser's first
  layer, which no scoring can skip, in the same framework and precision (torch GEMM for torch,
  a one-MatMul ONNX graph, quantized like the model for int8, for ONNX Runtime). The cases are
  timed in interleaved rounds, so that a slow spell of a noisy machine hits all of them;
- where the fixed cost goes (--profile): torch's profiler over the frames of N_a 0, op by op;
- accuracy: AUROC and AP of every variant on labelled token bags (--bags, default the sample
  test bag), and their difference from torch fp32 in points;
- node (--node): end-to-end latency through real Fast DDS (benchmarks/bench_node_latency.py's
  echo node and riskmonitor_node per backend) at N_a 50 and 300, and the check
  node p99 <= echo p99 + model p99 + 1 ms;
- score (--score): offline scoring with 2 workers against min(reading alone, model alone)
  (benchmarks/bench_score.py).

    python benchmarks/bench_floor.py                       # model + accuracy
    python benchmarks/bench_floor.py --profile --node --score --bags out/sim/bags/test_*

The first lines name the CPU (model, flags that matter) and the library versions.
"""
import argparse
import os
from pathlib import Path
import platform
import subprocess
import sys
import tempfile
import time

import numpy as np
import onnx
from onnx import helper, TensorProto
import onnxruntime as ort
import torch

from riskmonitor_ros import dataset, inference, metrics, onnx_model
from riskmonitor_ros.frame_scorer import RiskScorer
from riskmonitor_ros.resources import DEFAULT_CHECKPOINT, SOURCE_BAGS

AGENTS = (0, 1, 4, 50, 300)
VARIANTS = (('torch', 'fp32'), ('torch', 'bf16'), ('onnxruntime', 'fp32'),
            ('onnxruntime', 'int8'))
FLAGS = ('avx2', 'fma', 'avx512f', 'avx512_vnni', 'avx512_bf16', 'amx_bf16', 'amx_int8')
HERE = Path(__file__).resolve().parent


def cpu_line():
    """Return 'model name; flags that matter; cores'."""
    info = Path('/proc/cpuinfo').read_text() if Path('/proc/cpuinfo').exists() else ''
    model = next((line.split(':', 1)[1].strip() for line in info.splitlines()
                  if line.startswith('model name')), platform.processor() or '?')
    flags = next((line.split(':', 1)[1].split() for line in info.splitlines()
                  if line.startswith('flags')), [])
    have = [f for f in FLAGS if f in flags]
    return f'{model}; {" ".join(have) or "no AVX2"}; {os.cpu_count()} cores'


class GemmFloor:
    """x @ W of the fuser's first layer in one framework and precision."""

    def __init__(self, backend, precision, rows_in, cols, tmp):
        rng = np.random.default_rng(0)
        self.w = (rng.standard_normal((rows_in, cols)) / np.sqrt(rows_in)).astype(np.float32)
        self.backend, self.precision = backend, precision
        if backend == 'torch':
            self.w_t = torch.from_numpy(self.w).to(torch.bfloat16 if precision == 'bf16'
                                                   else torch.float32)
            return
        x = helper.make_tensor_value_info('x', TensorProto.FLOAT, [None, rows_in])
        y = helper.make_tensor_value_info('y', TensorProto.FLOAT, [None, cols])
        w = onnx.numpy_helper.from_array(self.w, 'w')
        graph = helper.make_graph([helper.make_node('MatMul', ['x', 'w'], ['y'])], 'gemm',
                                  [x], [y], [w])
        model = helper.make_model(graph, opset_imports=[helper.make_opsetid('', 18)])
        data = model.SerializeToString()
        if precision == 'int8':
            path = Path(tmp) / 'gemm.onnx'
            path.write_bytes(data)
            from onnxruntime.quantization import quantize_dynamic, QuantType
            with onnx_model._quiet_exporter():
                quantize_dynamic(str(path), str(Path(tmp) / 'gemm8.onnx'),
                                 weight_type=QuantType.QInt8)
            data = (Path(tmp) / 'gemm8.onnx').read_bytes()
        options = ort.SessionOptions()
        options.intra_op_num_threads = options.inter_op_num_threads = 1
        self.session = ort.InferenceSession(data, options, providers=['CPUExecutionProvider'])

    def call(self, x):
        """Return a callable that runs x @ W once."""
        if self.backend == 'torch':
            xt = torch.from_numpy(x).to(self.w_t.dtype)
            return lambda: torch.matmul(xt, self.w_t)
        return lambda: self.session.run(None, {'x': x})


def interleaved(calls, rounds, per_round):
    """Return {name: array of seconds} of callables timed in interleaved rounds."""
    times = {name: [] for name in calls}
    for name, call in calls.items():  # warm-up
        for _ in range(5):
            call()
    for _ in range(rounds):
        for name, call in calls.items():
            for _ in range(per_round):
                start = time.perf_counter()
                call()
                times[name].append(time.perf_counter() - start)
    return {name: np.array(t) for name, t in times.items()}


def model_part(scorers, floors, rounds, per_round):
    """Print and return {(variant, N_a): (p50, p99, floor p50)} in ms."""
    cfg = next(iter(scorers.values())).cfg
    rng = np.random.default_rng(0)
    rows = {}
    print('\nmodel time per frame (RiskScorer.score_all, 1 thread) and the GEMM floor of the '
          'same run, ms')
    print(f'{"variant":>18} {"N_a":>4} {"p50":>7} {"p99":>7} {"floor":>7} {"ratio":>6}')
    for n_agents in AGENTS:
        plan = rng.standard_normal(cfg.d, np.float32)
        motion = rng.standard_normal((n_agents, cfg.n_modes, cfg.d), np.float32)
        x = motion.reshape(n_agents, cfg.n_modes * cfg.d)
        calls = {}
        for variant, scorer in scorers.items():
            calls[variant] = (lambda s=scorer: s.score_all(plan, motion))
            calls[('floor', variant)] = floors[variant].call(x)
        times = interleaved(calls, rounds, per_round)
        for variant in scorers:
            t, f = times[variant] * 1e3, times[('floor', variant)] * 1e3
            p50, p99, floor = np.percentile(t, 50), np.percentile(t, 99), np.median(f)
            rows[variant, n_agents] = (p50, p99, floor)
            ratio = f'{p50 / floor:6.2f}' if n_agents >= 50 else '     -'
            print(f'{" ".join(variant):>18} {n_agents:4d} {p50:7.3f} {p99:7.3f} {floor:7.3f} '
                  f'{ratio}', flush=True)
    return rows


def weights_floor(scorer, repeats=200):
    """Print the time to read the torch scorer's inference weights once: batch 1's floor."""
    params = [t.detach().reshape(-1) for t in scorer.graph.graph.state_dict().values()
              if t.is_floating_point()]
    flat = torch.cat(params)
    for _ in range(10):
        flat.sum()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        flat.sum()
        times.append(time.perf_counter() - start)
    ms = 1e3 * float(np.median(times))
    size = flat.numel() * flat.element_size() / 1e6
    fuser = scorer.graph.graph.model.fuser_in_wide
    fuser_mb = fuser.numel() * fuser.element_size() / 1e6
    print(f'\nweights floor ({scorer.describe()}): reading all {size:.1f} MB of inference '
          f'weights once takes {ms:.3f} ms ({size / ms:.1f} GB/s). A frame of a few agents '
          f'reads each weight once, so this bounds its model time from below; a frame with no '
          f'agent skips the fuser\'s {fuser_mb:.1f} MB: {ms * (1 - fuser_mb / size):.3f} ms')
    return ms


def profile_part(scorer, frames=200):
    """Print torch's profile of N_a = 0 frames: where the fixed cost goes."""
    from torch.profiler import profile, record_function  # noqa: F401
    plan = np.zeros(scorer.d, np.float32)
    motion = np.zeros((0, scorer.n_modes, scorer.d), np.float32)
    for _ in range(50):
        scorer.score_all(plan, motion)
    with profile(record_shapes=True) as prof:
        for _ in range(frames):
            scorer.score_all(plan, motion)
    print(f'\nwhere a frame of N_a 0 goes ({scorer.describe()}), per frame:')
    events = prof.key_averages(group_by_input_shape=True)
    rows = sorted(events, key=lambda e: e.self_cpu_time_total, reverse=True)
    total = sum(e.self_cpu_time_total for e in rows) / frames
    print(f'  {total / 1e3:.3f} ms of op time in {sum(e.count for e in rows) // frames} ops')
    for e in rows[:15]:
        print(f'  {e.self_cpu_time_total / frames / 1e3:7.4f} ms  {e.count // frames:3d} x '
              f'{e.key:<22} {str(e.input_shapes)[:70]}')


def accuracy_part(scorers, bags, batch_size=64):
    """Print AUROC and AP of every variant on each labelled bag and on all of them together."""
    for group in ([[b] for b in bags] + [bags] if len(bags) > 1 else [bags]):
        accuracy_table(scorers, group, batch_size)


def accuracy_table(scorers, bags, batch_size):
    """Print AUROC and AP of every variant on labelled bags, and their cost against torch fp32."""
    cfg = next(iter(scorers.values())).cfg
    data = dataset.load_dataset(bags, d=cfg.d, n_modes=cfg.n_modes)
    print(f'\naccuracy on {", ".join(Path(b).name for b in bags)} ({len(data)} frames, '
          f'{int(data.labels.sum())} collision)')
    scores = {}
    for variant, scorer in scorers.items():
        risks = []
        for start in range(0, len(data), batch_size):
            plan, motion, mask, _ = data.batch(np.arange(start, min(start + batch_size,
                                                                    len(data))))
            risks.append(scorer.run(plan.float().numpy(), motion.float().numpy(),
                                    mask.numpy())[0])
        risk = np.concatenate(risks).astype(np.float64)
        scores[variant] = (metrics.auroc(data.labels, risk),
                           metrics.average_precision(data.labels, risk), risk)
    base = scores['torch', 'fp32']
    print(f'{"variant":>18} {"AUROC":>7} {"AP":>7} {"dAUROC":>7} {"dAP":>7} {"max|dr|":>8}')
    for variant, (auroc, ap, risk) in scores.items():
        print(f'{" ".join(variant):>18} {100 * auroc:7.2f} {100 * ap:7.2f} '
              f'{100 * (auroc - base[0]):+7.2f} {100 * (ap - base[1]):+7.2f} '
              f'{np.abs(risk - base[2]).max():8.1e}')
    return scores


def run_script(name, args):
    """Run another benchmark script of this folder, echoing its output."""
    command = [sys.executable, str(HERE / name), *args]
    print(f'\n$ {" ".join(["python", "benchmarks/" + name, *args])}', flush=True)
    return subprocess.run(command, check=False).returncode


def main():
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--checkpoint', type=Path, default=DEFAULT_CHECKPOINT)
    parser.add_argument('--bags', type=Path, nargs='+', default=[SOURCE_BAGS / 'sample_test'])
    parser.add_argument('--rounds', type=int, default=20)
    parser.add_argument('--per-round', type=int, default=10)
    parser.add_argument('--no-model', action='store_true',
                        help='skip the model timings (e.g. accuracy only, on a busy machine)')
    parser.add_argument('--profile', action='store_true', help='op-by-op profile of N_a 0')
    parser.add_argument('--node', action='store_true', help='also the node through Fast DDS')
    parser.add_argument('--score', action='store_true', help='also offline scoring')
    parser.add_argument('--frames', type=int, default=1000, help='node frames per case')
    parser.add_argument('--emulated-bf16', action='store_true',
                        help='time torch bf16 also where the CPU emulates it (no AVX512-BF16 or '
                             'AMX: many times slower than fp32, and never what precision auto '
                             'picks there)')
    args = parser.parse_args()
    torch.set_num_threads(1)
    print(f'CPU: {cpu_line()}')
    print(f'torch {torch.__version__}, onnxruntime {ort.__version__}, numpy {np.__version__}; '
          f'checkpoint {args.checkpoint.name}')
    variants = VARIANTS
    if inference.resolve_precision('auto', 'cpu') != 'bf16' and not args.emulated_bf16:
        variants = tuple(v for v in VARIANTS if v != ('torch', 'bf16'))
        print('torch bf16 skipped: emulated on this CPU (no AVX512-BF16 or AMX); '
              '--emulated-bf16 times it anyway')
    with tempfile.TemporaryDirectory() as tmp:
        exported = Path(tmp) / 'model.onnx'
        onnx_model.export(args.checkpoint, exported)
        scorers, floors = {}, {}
        for backend, precision in variants:
            path = args.checkpoint if backend == 'torch' else exported
            scorers[backend, precision] = RiskScorer(path, threads=1, precision=precision,
                                                     backend=backend)
        cfg = scorers['torch', 'fp32'].cfg
        for variant in variants:
            floors[variant] = GemmFloor(*variant, cfg.n_modes * cfg.d,
                                        cfg.n_members * cfg.hidden_dim, tmp)
        rows = {} if args.no_model else model_part(scorers, floors, args.rounds, args.per_round)
        if args.profile:
            weights_floor(scorers['torch', 'fp32'])
            profile_part(scorers['torch', 'fp32'])
        accuracy_part(scorers, [str(b) for b in args.bags])
        if rows:
            print('\ntargets: model p50 at N_a <= 4 (ms, target <= 1.0); at N_a 50 / 300 the '
                  'ratio to the floor (target <= 1.25)')
        for variant in variants if rows else ():
            small = max(rows[variant, n][0] for n in AGENTS if n <= 4)
            ratios = ' / '.join(f'{rows[variant, n][0] / rows[variant, n][2]:.2f}'
                                for n in (50, 300))
            print(f'{" ".join(variant):>18}: N_a <= 4 {small:.3f} ms; ratio {ratios}')
        if args.node and rows:
            for backend in ('torch', 'onnxruntime'):
                model_p99 = {n: max(rows[(backend, p), n][1] for p in ('fp32',))
                             for n in (50, 300)}
                run_script('bench_node_latency.py', [
                    '--kinds', 'echo', 'node', '--precision', 'fp32', '--threads', '1',
                    '--backend', backend, '--frames', str(args.frames),
                    '--model-p99', *(f'{model_p99[n]:.3f}' for n in (50, 300))])
        if args.score:
            run_script('bench_score.py', ['--precision', 'fp32', '--compression', 'zstd'])
    return 0


if __name__ == '__main__':
    sys.exit(main())
