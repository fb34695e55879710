"""Throughput of `riskmonitor score` at N_a = 50, d = 256, N_m = 6, a 4-member ensemble, CPU.

Writes a token bag of random float32 tokens (like a planner's activations, which zstd hardly
compresses) to a temporary directory, then times in one run, side by side:

- read: the bag reading alone as score's reader thread does it (bag.iter_frames: decompression,
  CRC checks, mcap record parsing, mcap_ros2 CDR decoding; then validation and padding);
- per precision, score: the whole verb in-process (reading, the model, the brake policy, CSV
  and summary; no plots), the figure of the issue: with its default of one worker process per
  core, each reading and scoring a part of the bag, and with --workers 1 (this process alone,
  reading on a thread beside the model);
- model: the forward passes alone on the same padded batches, folded as the verb runs them
  (inference.py) and, beside it, the trained module as it is.

    python benchmarks/bench_score.py                 # 3,000 frames, bf16 and fp32
    python benchmarks/bench_score.py --frames 6000 --precision bf16
    python benchmarks/bench_score.py --read-split    # also where the reading time goes
    python benchmarks/bench_score.py --tokens quantized   # the synthetic generator's levels

Other jobs on the machine lower the figures; the load average and the CPU milliseconds per frame
are printed beside them (CPU time is less sensitive to the load than wall time).
"""
import argparse
import contextlib
import copy
import io
import itertools
import os
from pathlib import Path
import resource
import shutil
import tempfile
import time
import zlib

from mcap.data_stream import ReadDataStream
from mcap.reader import make_reader
from mcap.records import Chunk, Message
from mcap.stream_reader import breakup_chunk
from mcap_ros2.decoder import DecoderFactory
import lz4.frame
import numpy as np
import torch
import zstandard

from riskmonitor_ros import bag, bag_scoring, inference, tokens
from riskmonitor_ros.checkpoint import save_checkpoint
from riskmonitor_ros.allocator import keep_freed_memory
from riskmonitor_ros.cli.main import main as cli_main
from riskmonitor_ros.inference import inference_model
from riskmonitor_ros.model import build_model, ModelConfig, predict_risk

D, N_MODES, N_AGENTS = 256, 6, 50


def write_bag(path, frames, quantized=False, seed=0, compression='zstd'):
    """Write `frames` frames of 50 agents' random tokens, 10 Hz, labels at 10 %.

    quantized rounds the tokens to the 1/16 levels of riskmonitor_ros.synthetic, which zstd
    compresses about 3x (and decompresses faster).
    """
    rng = np.random.default_rng(seed)

    def tokens(rows):
        x = rng.standard_normal((rows, D), np.float32)
        return (np.round(np.tanh(x) * 16) / 16).astype(np.float32) if quantized else x

    custom = {bag.META_D: str(D), bag.META_N_MODES: str(N_MODES),
              bag.META_PLANNER: 'random-tokens'}
    with bag.BagWriter(path, custom_data=custom, compression=compression) as writer:
        for i in range(frames):
            writer.write_frame(1_700_000_000 * 10**9 + i * 100_000_000, {
                bag.PLAN_TOKEN_TOPIC: tokens(1),
                bag.MOTION_TOKENS_TOPIC: tokens(N_AGENTS * N_MODES),
                bag.COLLISION_LOSS_TOPIC: np.array([[float(rng.random() < 0.1)]], np.float32),
            })


def _cpu_s():
    return sum(u.ru_utime + u.ru_stime for u in map(resource.getrusage, (
        resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN)))


def time_verb(ckpt, bag_path, out, precision, batch_size, threads, workers):
    """Return (frames/s, CPU s per frame, its worker processes' included) of the score verb."""
    argv = ['score', str(ckpt), str(bag_path), '--out', str(out), '--no-plots', '--quiet',
            '--precision', precision, '--batch-size', str(batch_size), '--threads',
            str(threads), '--workers', str(workers)]
    frames = bag.read_info(bag_path).message_counts[bag.PLAN_TOKEN_TOPIC]
    start, cpu = time.perf_counter(), _cpu_s()
    with contextlib.redirect_stdout(io.StringIO()):
        assert cli_main(argv) == 0
    return frames / (time.perf_counter() - start), (_cpu_s() - cpu) / frames


def time_model(model, bag_path, precision, batch_size, threads, fold=True):
    """Return frames/s of the forward passes alone, on batches padded beforehand.

    fold=False times the trained module as it is (cast to the precision), without the folding
    of inference.inference_model, for the side-by-side figure.
    """
    torch.set_num_threads(threads)
    # read_batches refills a batch's buffer two batches later: copy each batch as it comes
    dtype = inference.dtype_of(precision)
    batches = [(torch.from_numpy(b.plan_token), b.motion_tokens.clone(),
                torch.ones(b.motion_tokens.shape[:2], dtype=torch.bool))
               for b in bag_scoring.read_batches(bag_path, D, N_MODES, batch_size, dtype=dtype)]
    if fold:
        model = inference_model(model, precision)  # as score_bag does
    else:
        model = copy.deepcopy(model).to(dtype)
    predict_risk(model, batches[0][0].to(dtype), *batches[0][1:])  # warm-up
    start = time.perf_counter()
    for plan, motion, mask in batches:
        predict_risk(model, plan.to(dtype), motion, mask)
    return sum(len(b[0]) for b in batches) / (time.perf_counter() - start)


def time_read(bag_path, batch_size, dtype):
    """Return (frames/s, CPU s per frame) of reading, validating and padding (to dtype) alone."""
    frames, start, cpu = 0, time.perf_counter(), _cpu_s()
    for batch in bag_scoring.read_batches(bag_path, D, N_MODES, batch_size, dtype=dtype):
        frames += len(batch.stamp_ns)
    return frames / (time.perf_counter() - start), (_cpu_s() - cpu) / frames


def _chunks(stream, summary):
    """Yield the Chunk records of an indexed MCAP file in file order, as bag.py reads them."""
    for index in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
        stream.seek(index.chunk_start_offset + 1 + 8)
        yield Chunk.read(ReadDataStream(stream))


def _decompress(chunk):
    """Return a chunk's records bytes, as mcap decompresses them."""
    if chunk.compression == 'zstd':
        return zstandard.decompress(chunk.data, chunk.uncompressed_size)
    if chunk.compression == 'lz4':
        return lz4.frame.decompress(chunk.data)
    return chunk.data


def read_split(bag_path, batch_size, repeats=3):
    """Return [(stage, CPU s per frame)] of reading a token bag, each stage adding one step.

    The stages run in turn `repeats` times, so that other jobs' load falls on all alike; the
    least CPU time of each is returned.
    """
    mcap_path = bag.read_info(bag_path).mcap_paths[0]
    stream = open(mcap_path, 'rb')
    summary = make_reader(stream).get_summary()
    frames = bag.read_info(bag_path).message_counts[bag.PLAN_TOKEN_TOPIC]

    def messages():  # the bag holds the token topics only
        for chunk in _chunks(stream, summary):
            found = [r for r in breakup_chunk(chunk, validate_crc=True) if isinstance(r, Message)]
            found.sort(key=lambda m: m.log_time)
            yield from found

    def decoded():
        factory = DecoderFactory()
        decoders = {cid: factory.decoder_for(c.message_encoding, summary.schemas[c.schema_id])
                    for cid, c in summary.channels.items()}
        for message in messages():
            yield decoders[message.channel_id](message.data)

    def heap():
        stream.seek(0)
        reader = make_reader(stream, validate_crcs=True)
        return reader.iter_messages(topics=list(bag.TOKEN_TOPICS), log_time_order=True)

    stages = [
        ('file read of the chunk records', lambda: _chunks(stream, summary)),
        ('+ decompression', lambda: map(_decompress, _chunks(stream, summary))),
        ('+ chunk CRC32', lambda: (zlib.crc32(_decompress(c)) for c in _chunks(stream, summary))),
        ("+ mcap record parsing (breakup_chunk, bag.py's order)", messages),
        ("  (mcap's iter_messages, log-time heap, instead)", heap),
        ('+ mcap_ros2 CDR decoding', decoded),
        ('+ arrays (tokens.image_to_array)', lambda: map(tokens.image_to_array, decoded())),
        ('bag.iter_frames (frames by stamp)', lambda: bag.iter_frames(bag_path)),
        ('bag_scoring.read_batches (+ validation, padding)',
         lambda: bag_scoring.read_batches(bag_path, D, N_MODES, batch_size)),
    ]
    least = {}
    with stream:
        for _, (stage, items) in itertools.product(range(repeats), stages):
            cpu = _cpu_s()
            for _ in items():
                pass
            least[stage] = min(least.get(stage, np.inf), (_cpu_s() - cpu) / frames)
    return list(least.items())


def main():
    """Run the benchmark and print the reading line and one line per precision."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--frames', type=int, default=3000)
    parser.add_argument('--precision', nargs='+', default=['bf16', 'fp32'],
                        choices=('bf16', 'fp32'))
    parser.add_argument('--batch-size', type=int, default=64)
    parser.add_argument('--tokens', choices=('random', 'quantized'), default='random',
                        help='random float32 (like real activations) or 1/16 levels')
    parser.add_argument('--threads', type=int, default=0,
                        help="torch threads; 0 = the verb's default")
    parser.add_argument('--compression', nargs='+', default=['zstd', 'lz4', 'none'],
                        choices=sorted(bag.COMPRESSIONS),
                        help='MCAP chunk compressions of the bag, side by side')
    parser.add_argument('--read-split', action='store_true',
                        help='also print the CPU time of each reading stage')
    args = parser.parse_args()
    # The verb's torch threads from the start, so that reading pads with the same pool
    torch.set_num_threads(args.threads or max(1, (os.cpu_count() or 2) - 1))
    torch.manual_seed(0)
    tuned = keep_freed_memory()  # as the verb does, so that all figures share the allocator
    model = build_model(ModelConfig(d=D, n_modes=N_MODES, n_members=4)).eval()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        save_checkpoint(tmp / 'rm.safetensors', model, 0.5)
        print(f'{args.frames} frames of {args.tokens} tokens, N_a {N_AGENTS}, N_m {N_MODES}, '
              f'd {D}; {os.cpu_count()} CPUs, bf16 native: '
              f'{inference.resolve_precision("auto", "cpu") == "bf16"}, '
              f'freed memory kept: {tuned}')
        for k, compression in enumerate(args.compression):
            path = tmp / f'tokens_{compression}'
            started = time.perf_counter()
            write_bag(path, args.frames, args.tokens == 'quantized', compression=compression)
            size_mb = sum(f.stat().st_size for f in path.glob('*.mcap')) / 1e6
            print(f'[{compression}] bag {size_mb:.0f} MB (written in '
                  f'{time.perf_counter() - started:.0f} s)')
            if args.read_split:
                load = os.getloadavg()[0]
                for stage, cpu_per_frame in read_split(path, args.batch_size):
                    print(f'  read split: {stage:<55} {1e6 * cpu_per_frame:5.0f} CPU us per '
                          'frame')
                print(f'  (least of 3 runs each; load average {load:.1f} before)')
            load = os.getloadavg()[0]
            pad = args.precision[0]
            read, cpu_per_frame = time_read(path, args.batch_size,
                                            inference.dtype_of(pad))
            print(f'[{compression}] read: {read:7.0f} frames/s ({1e3 * cpu_per_frame:.2f} CPU ms '
                  f'per frame; bag reading, validation, padding to {pad}, one thread; load '
                  f'average {load:.1f} before)')
            for precision in args.precision:
                load = os.getloadavg()[0]
                verb, cpu_per_frame = time_verb(tmp / 'rm.safetensors', path,
                                                tmp / f'out_{compression}_{precision}',
                                                precision, args.batch_size, args.threads, 0)
                one, one_cpu = time_verb(tmp / 'rm.safetensors', path,
                                         tmp / f'out_{compression}_{precision}_1',
                                         precision, args.batch_size, args.threads, 1)
                line = (f'[{compression}] {precision}: score {verb:5.0f} frames/s '
                        f'({1e3 * cpu_per_frame:.2f} CPU ms a frame), --workers 1 {one:5.0f} '
                        f'({1e3 * one_cpu:.2f})')
                if k == 0:  # the model does not depend on the bag's compression
                    model_only = time_model(model, path, precision, args.batch_size,
                                            torch.get_num_threads())
                    unfolded = time_model(model, path, precision, args.batch_size,
                                          torch.get_num_threads(), fold=False)
                    line += (f'   model only {model_only:5.0f} frames/s (not folded '
                             f'{unfolded:5.0f})')
                print(f'{line}   (batch {args.batch_size}, {torch.get_num_threads()} torch '
                      f'threads, load average {load:.1f} before)')
            shutil.rmtree(path)  # the next compression's bag needs the disk


if __name__ == '__main__':
    main()
