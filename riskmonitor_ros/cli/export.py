"""riskmonitor export: a checkpoint as an ONNX model, for ONNX Runtime and C++ stacks."""
from pathlib import Path
import time

from riskmonitor_ros.cli import args as argtypes
from riskmonitor_ros.extras import missing_extra

HELP = ('Export a checkpoint to ONNX: the folded ensemble with its calibration and horizons, '
        'a dynamic agent count, the checkpoint record in the metadata (docs/onnx.md).')


def add_arguments(parser):
    """Declare the verb's arguments."""
    parser.add_argument('checkpoint', type=argtypes.existing_path, metavar='CKPT',
                        help='checkpoint written by riskmonitor train (.safetensors)')
    parser.add_argument('--onnx', type=Path, required=True, metavar='OUT.onnx',
                        help='the ONNX file to write')
    parser.add_argument('--int8', action='store_true',
                        help="quantize the matrix products to int8 (ONNX Runtime's dynamic "
                             'quantization; docs/performance.md has its accuracy cost)')
    parser.add_argument('--overwrite', action='store_true', help='replace an existing OUT')


def main(args):
    """Run the verb; return the exit code."""
    if args.onnx.exists() and not args.overwrite:
        raise FileExistsError(f'{args.onnx} exists; pass --overwrite to replace it')
    try:
        from riskmonitor_ros import onnx_model
        import onnx  # noqa: F401  (the exporter needs it; fail here with the extra's name)
        import onnxscript  # noqa: F401
    except ModuleNotFoundError as err:
        raise missing_extra('onnx', 'riskmonitor export', err) from None
    start = time.perf_counter()
    record = onnx_model.export(args.checkpoint, args.onnx, int8=args.int8)
    cfg = record.config
    print(f'wrote {args.onnx} ({args.onnx.stat().st_size / 1e6:.1f} MB, '
          f'{"int8" if args.int8 else "fp32"}, {time.perf_counter() - start:.1f} s): '
          f'{cfg.model} x{cfg.n_members}, d {cfg.d}, N_m {cfg.n_modes}, horizons '
          f'{list(cfg.horizon_s) or "none"}; inputs plan_token (B, {cfg.d}), motion_tokens '
          f'(B, N_a, {cfg.n_modes}, {cfg.d}), agent_mask (B, N_a); outputs risk (B,), '
          f'member_risk ({cfg.n_members}, B), horizon_risk (B, {len(cfg.horizon_steps)}), '
          f'member_horizon_risk ({cfg.n_members}, B, {len(cfg.horizon_steps)})')
    return 0
