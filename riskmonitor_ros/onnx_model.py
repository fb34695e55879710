"""A checkpoint exported to ONNX, and run under ONNX Runtime: the monitor for C++ stacks.

The exported graph is scoring_graph.ScoringGraph in float32 (the folded members, the
calibration, the members' mean and the time-to-collision horizons):

    inputs   plan_token (B, d) float32, motion_tokens (B, N_a, N_m, d) float32,
             agent_mask (B, N_a) bool (True where an agent slot is real; N_a >= 0)
    outputs  risk (B,), member_risk (E, B), horizon_risk (B, H), member_horizon_risk (E, B, H)

with B and N_a dynamic (N_a = 0 is a frame with no agent). The model's metadata
(`metadata_props`) carries the checkpoint's whole record under 'riskmonitor.*' keys: the
architecture, the brake threshold, the calibration, the thresholds of each mode, the fusion,
the shift score's statistics and the SHA-256 of the source checkpoint's weights, so an ONNX
file alone is a complete monitor and `read_record` refuses a file that is not one. docs/onnx.md
describes the interface for a C++ runtime. int8 (`quantize_int8`) is ONNX Runtime's dynamic
quantization of the matrix products. No ROS.
"""
import contextlib
import io
import json
import logging
from pathlib import Path
import warnings

import numpy as np
import torch

from riskmonitor_ros.checkpoint import (CheckpointError, FORMAT_VERSION, load_checkpoint,
                                        record_from_metadata)
from riskmonitor_ros.scoring_graph import INPUTS, OUTPUTS, ScoringGraph
from riskmonitor_ros.shift import ShiftModel, TENSORS as SHIFT_TENSORS

FORMAT = 'riskmonitor_ros.onnx'
PREFIX = 'riskmonitor.'
OPSET = 18
MAX_AGENTS = 4096  # the export's upper bound of N_a (ONNX Runtime does not enforce it)


def _example(cfg, batch=2, agents=3):
    return (torch.zeros(batch, cfg.d), torch.zeros(batch, agents, cfg.n_modes, cfg.d),
            torch.ones(batch, agents, dtype=torch.bool))


def metadata(model, record, weights_sha256):
    """Return the 'riskmonitor.*' metadata of an export: the record as the checkpoint has it."""
    meta = {'format': FORMAT, 'format_version': FORMAT_VERSION,
            'config': json.dumps(model.cfg.to_dict(), sort_keys=True),
            'threshold': repr(float(record.threshold)),
            'info': json.dumps(record.info, sort_keys=True),
            'checkpoint_weights_sha256': weights_sha256,
            'inputs': ','.join(INPUTS), 'outputs': ','.join(OUTPUTS)}
    if record.shift is not None:  # float64 statistics, exactly (repr round-trips)
        values = {k: np.asarray(v.double().numpy()).tolist()
                  for k, v in record.shift.tensors().items()}
        meta['shift'] = json.dumps({**values, 'threshold': record.shift.threshold})
    return {PREFIX + k: v for k, v in meta.items()}


@contextlib.contextmanager
def _quiet_exporter():
    # The exporter and the quantizer warn of things that do not concern the user (torchvision
    # ops it skips, axis names it merges, a pre-processing hint): keep them off the console.
    loggers = [logging.getLogger(name) for name in ('torch.onnx', 'torch.export', 'root')]
    levels = [logger.level for logger in loggers]
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')
        for logger in loggers:
            logger.setLevel(logging.ERROR)
        try:
            yield
        finally:
            for logger, level in zip(loggers, levels):
                logger.setLevel(level)


def export_bytes(checkpoint_path):
    """Return (the ONNX model of a checkpoint as bytes, its CheckpointInfo)."""
    import onnx  # the onnx extra: only where an export is made
    model, record = load_checkpoint(checkpoint_path)
    graph = ScoringGraph(model, 'fp32')
    agents = torch.export.Dim('agents', min=0, max=MAX_AGENTS)
    batch = torch.export.Dim('batch', min=1, max=65536)
    with _quiet_exporter():
        program = torch.onnx.export(
            graph, _example(model.cfg), dynamo=True, opset_version=OPSET, verbose=False,
            input_names=list(INPUTS), output_names=list(OUTPUTS),
            dynamic_shapes={'plan_token': {0: batch}, 'motion_tokens': {0: batch, 1: agents},
                            'agent_mask': {0: batch, 1: agents}})
        program.optimize()
    proto = program.model_proto
    from safetensors import safe_open
    with safe_open(str(checkpoint_path), framework='pt') as f:
        sha = f.metadata()['weights_sha256']
    for key, value in metadata(model, record, sha).items():
        entry = proto.metadata_props.add()
        entry.key, entry.value = key, value
    proto.doc_string = 'RiskMonitor collision-risk ensemble (riskmonitor_ros); see metadata'
    buffer = io.BytesIO()
    onnx.save_model(proto, buffer)
    return buffer.getvalue(), record


def export(checkpoint_path, out_path, int8=False):
    """Write the ONNX export of a checkpoint to out_path (int8: quantized); return the record."""
    data, record = export_bytes(checkpoint_path)
    out = Path(out_path)
    out.parent.mkdir(parents=True, exist_ok=True)
    if int8:
        data = quantize_int8(data)
    out.write_bytes(data)
    return record


def quantize_int8(model_bytes):
    """Return an export's bytes with its matrix products dynamically quantized to int8."""
    import onnx
    from onnxruntime.quantization import quantize_dynamic, QuantType
    import tempfile
    with tempfile.TemporaryDirectory() as tmp:
        src, dst = Path(tmp) / 'fp32.onnx', Path(tmp) / 'int8.onnx'
        src.write_bytes(model_bytes)
        with _quiet_exporter():
            quantize_dynamic(str(src), str(dst), weight_type=QuantType.QInt8,
                             op_types_to_quantize=['MatMul'])
        proto = onnx.load(str(dst))
    props = {p.key: p.value for p in onnx.load_from_string(model_bytes).metadata_props}
    del proto.metadata_props[:]
    for key, value in {**props, PREFIX + 'precision': 'int8'}.items():
        entry = proto.metadata_props.add()
        entry.key, entry.value = key, value
    return proto.SerializeToString()


def read_record(path, model_bytes=None):
    """Return (CheckpointInfo with its shift model, the SHA-256 of the source weights, precision).

    Raises CheckpointError, naming the file, for anything that is not a riskmonitor export.
    """
    import onnx
    path = Path(path)
    try:
        proto = (onnx.load_from_string(model_bytes) if model_bytes is not None
                 else onnx.load(str(path), load_external_data=False))
    except Exception as err:  # onnx raises DecodeError and others: one line for the user
        raise CheckpointError(f'{path}: not a readable ONNX file ({type(err).__name__})') from None
    meta = {p.key[len(PREFIX):]: p.value for p in proto.metadata_props
            if p.key.startswith(PREFIX)}
    record = record_from_metadata(path, meta, FORMAT, 'ONNX export',
                                  '; make one with riskmonitor export')
    if 'shift' in meta:
        try:
            shift = json.loads(meta['shift'])
            record.shift = ShiftModel.from_tensors(
                {k: torch.tensor(shift[k], dtype=torch.float64) for k in
                 (f'shift.{name}' for name in SHIFT_TENSORS)}, shift['threshold'])
        except (KeyError, ValueError, TypeError) as err:
            raise CheckpointError(f'{path}: invalid shift statistics in its metadata '
                                  f'({err})') from None
    if 'checkpoint_weights_sha256' not in meta:
        raise CheckpointError(f'{path}: no source checkpoint digest in its metadata')
    _check_graph(path, proto, record.config)
    return record, meta['checkpoint_weights_sha256'], meta.get('precision', 'fp32')


def _check_graph(path, proto, cfg):
    names = [i.name for i in proto.graph.input]
    outputs = [o.name for o in proto.graph.output]
    if tuple(names) != INPUTS or tuple(outputs) != OUTPUTS:
        raise CheckpointError(f'{path}: graph inputs {names} / outputs {outputs} are not '
                              f"a riskmonitor export's {list(INPUTS)} / {list(OUTPUTS)}")
    want = {'plan_token': (None, cfg.d), 'motion_tokens': (None, None, cfg.n_modes, cfg.d)}
    for value in proto.graph.input:
        if value.name not in want:
            continue
        dims = [d.dim_value if d.HasField('dim_value') else None
                for d in value.type.tensor_type.shape.dim]
        if tuple(dims) != want[value.name]:
            raise CheckpointError(f'{path}: input {value.name} has shape {dims}, its record '
                                  f'(d {cfg.d}, N_m {cfg.n_modes}) needs {list(want[value.name])}')


class OnnxGraph:
    """An export under ONNX Runtime with ScoringGraph's call: numpy in, numpy out."""

    def __init__(self, path, model_bytes=None, threads=1):
        import onnxruntime as ort
        self.record, self.weights_sha256, self.precision = read_record(path, model_bytes)
        options = ort.SessionOptions()
        options.intra_op_num_threads = int(threads) if threads else 1
        options.inter_op_num_threads = 1
        options.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
        options.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
        self.session = ort.InferenceSession(
            model_bytes if model_bytes is not None else str(path), options,
            providers=['CPUExecutionProvider'])
        self.cfg = self.record.config

    def __call__(self, plan_token, motion_tokens, agent_mask):
        """Return the four outputs (numpy float32) of (B, d), (B, N_a, N_m, d), (B, N_a)."""
        feeds = {'plan_token': np.ascontiguousarray(plan_token, np.float32),
                 'motion_tokens': np.ascontiguousarray(motion_tokens, np.float32),
                 'agent_mask': np.ascontiguousarray(agent_mask, np.bool_)}
        return self.session.run(None, feeds)


class OnnxExport:
    """An export's bytes and record for offline scoring: picklable, one session per process.

    bag_scoring scores with it where it would with a torch model (`cfg` and `shift` alike);
    forked workers each open their own ONNX Runtime session on first use.
    """

    def __init__(self, data, path, threads=1):
        self.data, self.path, self.threads = data, Path(path), threads
        self.record, self.weights_sha256, self.precision = read_record(path, data)
        self.cfg, self.shift = self.record.config, self.record.shift
        self._graph = None

    @classmethod
    def load(cls, path, precision='auto', threads=1):
        """Return the export of a .onnx file, or of a checkpoint exported now, at a precision.

        precision: 'fp32' or 'int8' ('auto': the file's own, fp32 for a checkpoint).
        """
        path = Path(path)
        if path.suffix.lower() == '.onnx':
            if not path.is_file():
                raise CheckpointError(f'{path}: no such ONNX file')
            data = path.read_bytes()
        else:
            data = export_bytes(path)[0]
        if precision not in ('auto', 'fp32', 'int8'):
            raise ValueError(f"precision must be auto, fp32 or int8 under backend onnxruntime, "
                             f"got {precision!r}")
        export = cls(data, path, threads)
        if precision == 'fp32' and export.precision == 'int8':
            raise CheckpointError(f'{path}: an int8 export; run it at precision int8 or auto, '
                                  'or export the checkpoint again without --int8')
        if precision == 'int8' and export.precision == 'fp32':
            export = cls(quantize_int8(data), path, threads)
        return export

    def __getstate__(self):
        return {**self.__dict__, '_graph': None}

    def graph(self):
        """Return this process's OnnxGraph of the export (made on first use)."""
        if self._graph is None:
            self._graph = OnnxGraph(self.path, self.data, self.threads)
        return self._graph
