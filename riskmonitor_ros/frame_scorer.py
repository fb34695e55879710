"""Score one planner frame with a checkpoint's ensemble: all members in one batched pass.

Two backends run the same function (scoring_graph.ScoringGraph): torch, in fp32 or bf16 (the
weights cast once at load, inference.inference_model, not per call as autocast does: for a
single frame autocast's weight casts cost more than its faster GEMMs save), and ONNX Runtime
(onnx_model.py), in fp32 or int8 (dynamic quantization of the matrix products). The model may
be a checkpoint (.safetensors; under onnxruntime it is exported in memory at load) or an ONNX
export (`riskmonitor export`, onnxruntime only). precision 'auto' measures the backend's
precisions on frames of the checkpoint's shape at load and keeps the fastest, fp32 unless
another is at least AUTO_MARGIN faster (docs/performance.md has the figures per CPU). Under
torch, a probe first times one matrix product of the model's widest layer in both precisions
(milliseconds, bf16_may_pay): bf16's graph is built and timed only where that product is not
EMULATED_RATIO times slower in bf16. Where bf16 is emulated (no AVX512-BF16 or AMX) the probe's
product is 4.8 times slower on a 2-core AMD EPYC (15 times at 50 rows), and building and warming
the bf16 graph there took about 30 s of CPU at every node start with the bundled checkpoint.
"""
from pathlib import Path
import time
import warnings

import numpy as np
import torch

from riskmonitor_ros.checkpoint import CheckpointError, load_checkpoint
from riskmonitor_ros.scoring_graph import ScoringGraph

# The node's token arrays are read-only views of its messages; the graph only reads its
# inputs, so torch's warning about non-writable arrays does not apply.
warnings.filterwarnings('ignore', message='The given NumPy array is not writable',
                        category=UserWarning, module=__name__)

BACKENDS = ('torch', 'onnxruntime')
BACKEND_PRECISIONS = {'torch': ('fp32', 'bf16'), 'onnxruntime': ('fp32', 'int8')}
PRECISIONS = ('auto', 'fp32', 'bf16', 'int8')
WARM_AGENTS = 64  # agent counts warmed up at load, so that the first real frames are fast
AUTO_AGENTS = (4, 50)  # the frames 'auto' times: a few agents and a dense scene
AUTO_REPEATS = 15
AUTO_MARGIN = 0.10  # a lower precision is kept only when this much faster than fp32
EMULATED_RATIO = 2.0  # bf16 products this many times slower than fp32: emulated, not timed


def is_onnx(path):
    """Return whether a model path is an ONNX export (by its suffix)."""
    return Path(path).suffix.lower() == '.onnx'


class TorchGraph:
    """A ScoringGraph on a torch device with numpy in and out, as onnx_model.OnnxGraph."""

    def __init__(self, model, precision, device):
        self.graph = ScoringGraph(model, precision).to(device)
        self.device = device

    def __call__(self, plan_token, motion_tokens, agent_mask):
        with torch.inference_mode():
            out = self.graph(torch.as_tensor(plan_token, device=self.device),
                             torch.as_tensor(motion_tokens, device=self.device),
                             torch.as_tensor(agent_mask, device=self.device))
        return [t.cpu().numpy() for t in out]


def _graphs(path, backend, precisions, device, threads):
    """Return ({precision: graph}, CheckpointInfo) of a model file under a backend."""
    if backend == 'torch':
        if is_onnx(path):
            raise CheckpointError(f'{path}: an ONNX export runs under backend onnxruntime, '
                                  'not torch (or give the checkpoint it was exported from)')
        model, record = load_checkpoint(path, device)
        if len(precisions) > 1 and not bf16_may_pay(record.config, device):  # auto
            precisions = ('fp32',)
        return {p: TorchGraph(model, p, device) for p in precisions}, record
    from riskmonitor_ros import onnx_model  # the onnx extra: only for this backend
    if torch.device(device).type != 'cpu':
        raise ValueError(f'backend onnxruntime runs on the CPU, not {device}')
    # The file's own precision, or the one asked for; auto also tries int8 beside an fp32 one.
    wanted = precisions[0] if len(precisions) == 1 else 'auto'
    base = onnx_model.OnnxExport.load(path, wanted, threads)
    graphs = {base.precision: base.graph()}
    if wanted == 'auto' and base.precision == 'fp32':
        graphs['int8'] = onnx_model.OnnxExport(onnx_model.quantize_int8(base.data), path,
                                               threads).graph()
    return graphs, base.record


def bf16_may_pay(cfg, device, rows=16, repeats=3):
    """Return False where bf16 is emulated: one product of the model's widest layer (rows agents'
    mode tokens into every member's fuser) is over EMULATED_RATIO times slower in bf16 than fp32.

    A probe of milliseconds: the fastest of 1 + repeats fp32 products against the faster of two
    bf16 ones (the first call of each pays its set-up). Where it passes, the graphs' own timing
    decides.
    """
    if torch.device(device).type != 'cpu':
        return True  # the GPU's bf16 is native: let the graphs' timing decide
    generator = torch.Generator().manual_seed(0)
    x = torch.randn((rows, cfg.n_modes * cfg.d), generator=generator)
    # the members' first fuser layers side by side, as the folded graph runs them
    w = torch.randn((cfg.n_modes * cfg.d, cfg.n_members * cfg.hidden_dim), generator=generator)

    def seconds(a, b, calls):
        times = []
        for _ in range(calls):
            start = time.perf_counter()
            a @ b
            times.append(time.perf_counter() - start)
        return min(times)

    with torch.inference_mode():
        fp32 = seconds(x, w, 1 + repeats)
        bf16 = seconds(x.bfloat16(), w.bfloat16(), 2)
    return bf16 <= EMULATED_RATIO * fp32


def _time_frames(graph, d, n_modes):
    rng = np.random.default_rng(0)
    seconds = 0.0
    for n_agents in AUTO_AGENTS:
        inputs = (rng.standard_normal((1, d), np.float32),
                  rng.standard_normal((1, n_agents, n_modes, d), np.float32),
                  np.ones((1, n_agents), bool))
        graph(*inputs)
        times = []
        for _ in range(AUTO_REPEATS):
            start = time.perf_counter()
            graph(*inputs)
            times.append(time.perf_counter() - start)
        seconds += float(np.median(times))
    return seconds


class RiskScorer:
    """A loaded ensemble that turns (plan token, motion tokens) into risks."""

    def __init__(self, checkpoint_path, device='cpu', threads=0, precision='auto',
                 backend='torch'):
        """precision: a backend's ('fp32', 'bf16' torch, 'int8' onnxruntime) or 'auto'."""
        if backend not in BACKENDS:
            raise ValueError(f'backend must be one of {BACKENDS}, got {backend!r}')
        if precision != 'auto' and precision not in BACKEND_PRECISIONS[backend]:
            raise ValueError(f'precision must be one of {("auto",) + BACKEND_PRECISIONS[backend]}'
                             f' under backend {backend}, got {precision!r}')
        if threads and backend == 'torch':
            torch.set_num_threads(int(threads))
        self.path = Path(checkpoint_path)
        self.backend, self.device = backend, device
        candidates = BACKEND_PRECISIONS[backend] if precision == 'auto' else (precision,)
        graphs, self.record = _graphs(self.path, backend, candidates, device, threads)
        self.cfg = self.record.config
        for graph in graphs.values():
            self._warm(graph)
        # ms of AUTO_AGENTS' frames per precision, when 'auto' measured them
        self.timings = {}
        if len(graphs) > 1:
            self.timings = {p: 1e3 * _time_frames(g, self.d, self.n_modes)
                            for p, g in graphs.items()}
            fastest = min(self.timings, key=self.timings.get)
            keep = ('fp32' if self.timings[fastest] > (1 - AUTO_MARGIN) * self.timings['fp32']
                    else fastest)
        else:
            keep = next(iter(graphs))
        self.precision, self.graph = keep, graphs[keep]

    def _warm(self, graph):
        # torch initialises lazily, and in bf16 oneDNN builds its kernels for every new agent
        # count (a few ms more at its first frame): one pass per count up to WARM_AGENTS now
        # keeps the first real frames fast. Larger counts pay that once, at their first frame.
        for n_agents in (*range(WARM_AGENTS + 1), 8):
            graph(np.zeros((1, self.d), np.float32),
                  np.zeros((1, n_agents, self.n_modes, self.d), np.float32),
                  np.ones((1, n_agents), bool))

    def shift_score(self, plan_token, motion_tokens):
        """Return the frame's shift score (shift.py), or None for a checkpoint without one."""
        shift = self.record.shift
        return None if shift is None else shift.score_frame(plan_token, motion_tokens)

    def is_shifted(self, score):
        """Return whether a shift score is over the checkpoint's warning level."""
        return score is not None and score > self.record.shift.threshold

    @property
    def horizons_s(self):
        """Return the time-to-collision horizons in seconds (empty: a model without them)."""
        return tuple(self.cfg.horizon_s)

    @property
    def d(self):
        """Return the token width the checkpoint was trained on."""
        return self.cfg.d

    @property
    def n_modes(self):
        """Return N_m."""
        return self.cfg.n_modes

    @property
    def n_members(self):
        """Return the ensemble size."""
        return self.cfg.n_members

    def describe(self):
        """Return 'backend precision' and, when 'auto' chose it, the timings it chose by."""
        text = f'{self.backend} {self.precision}'
        if self.timings:
            text += ' (auto: ' + ', '.join(f'{p} {ms:.2f} ms' for p, ms in
                                           self.timings.items()) + ')'
        return text

    def run(self, plan_tokens, motion_tokens, agent_mask):
        """Return the graph's four outputs (numpy) of (B, d), (B, N_a, N_m, d), (B, N_a)."""
        return self.graph(plan_tokens, motion_tokens, agent_mask)

    def _frame(self, plan_token, motion_tokens):
        motion = np.asarray(motion_tokens, np.float32)
        return self.graph(np.asarray(plan_token, np.float32).reshape(1, self.d), motion[None],
                          np.ones((1, motion.shape[0]), bool))

    def score(self, plan_token, motion_tokens):
        """Return (ensemble risk, member risks (E,)) for plan (d,) and motion (N_a, N_m, d)."""
        risk, members = self._frame(plan_token, motion_tokens)[:2]
        return float(risk[0]), members[:, 0].astype(np.float64)

    def score_all(self, plan_token, motion_tokens):
        """Return (risk, member risks (E,), horizon risks (H,)) of one frame in one pass.

        The horizon risks are P(collision within each of horizons_s); H is 0 without them.
        """
        risk, members, horizons, _ = self._frame(plan_token, motion_tokens)
        return (float(risk[0]), members[:, 0].astype(np.float64),
                horizons[0].astype(np.float64))
