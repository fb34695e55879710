"""Self-describing, pickle-free checkpoints: one safetensors file whose header holds the record.

The safetensors metadata carries the architecture (ModelConfig), the default brake threshold,
the training-data fingerprint, validation metrics and a SHA-256 over the weights, so the loader
rebuilds the model from the file alone and refuses a file that was altered or does not match.
"""
from dataclasses import dataclass, field
import hashlib
import json
from pathlib import Path

from safetensors import safe_open, SafetensorError
from safetensors.torch import save_file
import torch

from riskmonitor_ros.calibration import Calibration
from riskmonitor_ros.errors import CheckpointError  # raised here; defined without torch
from riskmonitor_ros.fusion import Fusion
from riskmonitor_ros.model import build_model, ModelConfig
from riskmonitor_ros.shift import ShiftModel

FORMAT = 'riskmonitor_ros.checkpoint'
FORMAT_VERSION = '1'
SHIFT_PREFIX = 'shift.'  # tensors of the shift score, beside the weights
# Untrusted files: the safetensors header (tensor table and the record) may declare at most
# this before it is read; the bundled checkpoint's is under 64 KiB.
MAX_HEADER_BYTES = 16 * 2**20


@dataclass
class CheckpointInfo:
    """Everything a checkpoint records besides its weights."""

    config: ModelConfig
    threshold: float  # default brake threshold on the ensemble risk (the max_f1 mode's)
    info: dict = field(default_factory=dict)  # training data, validation metrics, settings
    shift: ShiftModel | None = None  # the shift score's statistics (load_checkpoint sets it)

    @property
    def calibration(self):
        """Return the Calibration fitted on validation, or None (checkpoints before it)."""
        data = self.info.get('calibration')
        return None if data is None else Calibration.from_dict(data)

    @property
    def fusion(self):
        """Return the Fusion with the planner's geometry fitted on validation, or None."""
        data = self.info.get('fusion')
        return None if data is None else Fusion.from_dict(data)


def weights_digest(state_dict):
    """Return a SHA-256 hex digest over tensor names, dtypes, shapes and bytes."""
    digest = hashlib.sha256()
    for name in sorted(state_dict):
        tensor = state_dict[name].detach().cpu().contiguous()
        digest.update(f'{name}|{tensor.dtype}|{tuple(tensor.shape)}|'.encode())
        digest.update(tensor.view(torch.uint8).numpy().tobytes() if tensor.numel() else b'')
    return digest.hexdigest()


WEIGHTS_DTYPES = {'float32': torch.float32, 'float16': torch.float16,
                  'bfloat16': torch.bfloat16}


def save_checkpoint(path, model, threshold, info=None, weights_dtype='float32', shift=None):
    """Write the model's weights and record to `path` (a .safetensors file).

    weights_dtype 'float16' or 'bfloat16' stores floating-point weights at half size; the
    loader upcasts them to float32 and checks the SHA-256 of what is stored. `shift` (a
    ShiftModel) is stored beside the weights, in float32, its threshold in the record.
    """
    if not 0.0 <= threshold <= 1.0:
        raise ValueError(f'threshold must be in [0, 1], got {threshold}')
    if weights_dtype not in WEIGHTS_DTYPES:
        raise ValueError(f'weights_dtype must be one of {sorted(WEIGHTS_DTYPES)}, got '
                         f'{weights_dtype!r}')
    dtype = WEIGHTS_DTYPES[weights_dtype]
    state = {k: (v.to(dtype) if v.is_floating_point() else v).detach().cpu().contiguous()
             for k, v in model.state_dict().items()}  # the weights; shift stays float64
    if shift is not None:
        state.update(shift.tensors())
        info = {**(info or {}), 'shift_threshold': shift.threshold}
    metadata = {
        'format': FORMAT,
        'format_version': FORMAT_VERSION,
        'config': json.dumps(model.cfg.to_dict(), sort_keys=True),
        'threshold': repr(float(threshold)),
        'info': json.dumps(info or {}, sort_keys=True),
        'weights_sha256': weights_digest(state),
    }
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    save_file(state, str(path), metadata=metadata)


def read_checkpoint_info(path):
    """Return the CheckpointInfo of a file without loading its weights."""
    return _read(path, load_weights=False)[0]


def load_checkpoint(path, device='cpu'):
    """Return (model in eval mode, CheckpointInfo); raise CheckpointError on any mismatch."""
    record, state = _read(path, load_weights=True)
    shift = {k: state.pop(k) for k in [k for k in state if k.startswith(SHIFT_PREFIX)]}
    if shift:
        try:
            record.shift = ShiftModel.from_tensors(shift, record.info['shift_threshold'])
        except (KeyError, TypeError, ValueError, IndexError) as err:
            raise CheckpointError(f'{path}: invalid shift statistics ({err})') from None
    model = build_model(record.config)
    # Half-precision weights are upcast to the model's float32.
    model.load_state_dict({k: v.float() if v.is_floating_point() else v
                           for k, v in state.items()})
    model.calibration = record.calibration  # predict_risk returns calibrated risks
    model.shift = record.shift  # offline scoring gives each frame's shift score
    return model.to(device).eval(), record


def _check_header(path):
    """Refuse, before anything is parsed or allocated, a safetensors header (its 8-byte little
    endian length) over MAX_HEADER_BYTES or past the end of the file."""
    size = path.stat().st_size
    with open(path, 'rb') as stream:
        head = stream.read(8)
    if len(head) < 8:
        raise CheckpointError(f'{path}: not a readable safetensors file ({size} bytes)')
    length = int.from_bytes(head, 'little')
    if length > MAX_HEADER_BYTES or 8 + length > size:
        raise CheckpointError(f'{path}: its header declares {length} bytes, over the '
                              f'{MAX_HEADER_BYTES} byte limit or past the end of the {size} '
                              'byte file (not read)')


def _read(path, load_weights):
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f'{path}: no such checkpoint file')
    _check_header(path)
    try:
        with safe_open(str(path), framework='pt') as f:
            meta = f.metadata() or {}
            record = record_from_metadata(path, meta)
            if load_weights:  # shapes checked against the config before a tensor is read
                _check_shapes(path, record.config, {k: f.get_slice(k).get_shape()
                                                    for k in f.keys()})
            state = {k: f.get_tensor(k) for k in f.keys()} if load_weights else None
    except (SafetensorError, OSError, ValueError) as err:
        raise CheckpointError(f'{path}: not a readable safetensors file ({err})') from None
    if state is not None and weights_digest(state) != meta.get('weights_sha256'):
        raise CheckpointError(f'{path}: weights do not match their recorded SHA-256; the file '
                              'was altered or damaged')
    return record, state


def _check_shapes(path, config, shapes):
    """Refuse tensors that do not match the recorded architecture, built on the meta device
    (no memory), so that a record claiming a huge model allocates nothing."""
    with torch.device('meta'):
        expected = build_model(config).state_dict()
    shapes = {k: tuple(v) for k, v in shapes.items() if not k.startswith(SHIFT_PREFIX)}
    problems = [f'missing tensor {k}' for k in expected if k not in shapes]
    problems += [f'unexpected tensor {k}' for k in shapes if k not in expected]
    problems += [f'{k} has shape {shapes[k]}, the config needs {tuple(expected[k].shape)}'
                 for k in expected if k in shapes and shapes[k] != tuple(expected[k].shape)]
    if problems:
        raise CheckpointError(f'{path}: weights do not match the recorded architecture: '
                              + '; '.join(problems[:5]))


def record_from_metadata(path, meta, expected_format=FORMAT, what='checkpoint', hint=''):
    """Return the CheckpointInfo that a file's metadata strings record (a checkpoint's, or an
    ONNX export's with its own format name); CheckpointError naming the file otherwise."""
    if meta.get('format') != expected_format:
        raise CheckpointError(f'{path}: not a riskmonitor_ros {what} (format '
                              f'{meta.get("format")!r}){hint}')
    if meta.get('format_version') != FORMAT_VERSION:
        raise CheckpointError(f'{path}: {what} format version {meta.get("format_version")!r}'
                              f' is not supported (this build reads {FORMAT_VERSION})')
    try:
        config = ModelConfig.from_dict(json.loads(meta['config']))
        threshold = float(meta['threshold'])
        record = CheckpointInfo(config, threshold, json.loads(meta.get('info', '{}')))
        record.calibration, record.fusion  # a malformed one fails here
    except (KeyError, ValueError, TypeError) as err:
        raise CheckpointError(f'{path}: invalid {what} record ({err})') from None
    if not 0.0 <= threshold <= 1.0:
        raise CheckpointError(f'{path}: recorded threshold {threshold} is not in [0, 1]')
    return record
