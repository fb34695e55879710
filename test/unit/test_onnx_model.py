"""The ONNX export under ONNX Runtime against the torch model, and the files it refuses."""
import json

import numpy as np
import onnx
from onnx import helper, TensorProto
import pytest
import torch

from riskmonitor_ros import onnx_model
from riskmonitor_ros.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from riskmonitor_ros.cli.main import main as cli_main
from riskmonitor_ros.frame_scorer import RiskScorer
from riskmonitor_ros.inference import inference_model
from riskmonitor_ros.model import build_model, ModelConfig, predict_all
from riskmonitor_ros.resources import DEFAULT_CHECKPOINT
from riskmonitor_ros.scoring_graph import ScoringGraph


@pytest.fixture(scope='module')
def bundled(tmp_path_factory):
    """The bundled checkpoint's fp32 export, through the CLI as a user makes it."""
    out = tmp_path_factory.mktemp('onnx') / 'rm.onnx'
    assert cli_main(['export', str(DEFAULT_CHECKPOINT), '--onnx', str(out)]) == 0
    return out


def _batch(rng, batch, agents, n_modes=6, d=256, pad=0.0):
    mask = np.ones((batch, agents), bool)
    if pad:  # padded slots: False in the mask, garbage in the tokens
        mask = rng.random((batch, agents)) >= pad
    return (rng.standard_normal((batch, d), np.float32),
            rng.standard_normal((batch, agents, n_modes, d), np.float32), mask)


@pytest.mark.parametrize('batch,agents,pad', [(1, 0, 0), (1, 1, 0), (1, 50, 0), (1, 300, 0),
                                              (5, 0, 0), (4, 37, 0.4), (3, 300, 0.7)])
def test_the_export_equals_the_torch_model(bundled, batch, agents, pad):
    rng = np.random.default_rng(agents + batch)
    inputs = _batch(rng, batch, agents, pad=pad)
    got = onnx_model.OnnxGraph(bundled)(*inputs)
    model, _ = load_checkpoint(DEFAULT_CHECKPOINT)
    with torch.inference_mode():  # the trained model through the library's own predict_all
        want = predict_all(inference_model(model, 'fp32'),
                           *(torch.from_numpy(x) for x in inputs))
    e, h = model.cfg.n_members, len(model.cfg.horizon_steps)
    assert [g.shape for g in got] == [(batch,), (e, batch), (batch, h), (e, batch, h)]
    for name, g, w in zip(onnx_model.OUTPUTS, got, want):
        np.testing.assert_allclose(g, w.numpy(), atol=1e-5, rtol=0, err_msg=name)


def test_the_record_travels_in_the_metadata(bundled):
    record, sha, precision = onnx_model.read_record(bundled)
    want = load_checkpoint(DEFAULT_CHECKPOINT)[1]
    assert precision == 'fp32' and len(sha) == 64
    assert record.config == want.config and record.threshold == want.threshold
    assert record.info == want.info
    plan, motion = np.ones(256, np.float32), np.full((3, 6, 256), 0.5, np.float32)
    assert record.shift.score_frame(plan, motion) == want.shift.score_frame(plan, motion)
    # The scorer reads an export alone (no checkpoint beside it) and scores as torch does.
    scorer = RiskScorer(bundled, precision='fp32', backend='onnxruntime')
    torch_scorer = RiskScorer(DEFAULT_CHECKPOINT, precision='fp32')
    assert scorer.horizons_s == torch_scorer.horizons_s and scorer.record.calibration
    rng = np.random.default_rng(0)
    for n_agents in (0, 2, 9):
        frame = (plan, rng.standard_normal((n_agents, 6, 256), np.float32))
        a, b = scorer.score_all(*frame), torch_scorer.score_all(*frame)
        np.testing.assert_allclose(np.hstack([[a[0]], a[1], a[2]]),
                                   np.hstack([[b[0]], b[1], b[2]]), atol=1e-5)


def test_int8_stays_close_and_says_so(tmp_path):
    ckpt = tmp_path / 'small.safetensors'
    torch.manual_seed(0)
    save_checkpoint(ckpt, build_model(ModelConfig(d=32, n_modes=6, n_members=2, n_heads=4,
                                                  ffn_dim=32, hidden_dim=16)), 0.5)
    out = tmp_path / 'small8.onnx'
    assert cli_main(['export', str(ckpt), '--onnx', str(out), '--int8']) == 0
    assert onnx_model.read_record(out)[2] == 'int8'
    int8 = RiskScorer(out, backend='onnxruntime')  # auto: an int8 file runs at int8
    assert int8.precision == 'int8'
    fp32 = RiskScorer(ckpt, precision='fp32')
    rng = np.random.default_rng(0)
    diffs = [abs(int8.score(p[0], m[0])[0] - fp32.score(p[0], m[0])[0])
             for p, m, _ in (_batch(rng, 1, n, d=32) for n in (0, 3, 20))]
    assert 0 < max(diffs) < 0.05
    with pytest.raises(CheckpointError, match='int8 export'):
        RiskScorer(out, backend='onnxruntime', precision='fp32')


def _plain_onnx(path, d=256):
    node = helper.make_node('Identity', ['plan_token'], ['risk'])
    graph = helper.make_graph([node], 'g', [helper.make_tensor_value_info(
        'plan_token', TensorProto.FLOAT, [None, d])],
        [helper.make_tensor_value_info('risk', TensorProto.FLOAT, [None, d])])
    onnx.save(helper.make_model(graph), str(path))


def test_files_that_are_not_a_matching_export_are_refused_naming_them(bundled, tmp_path):
    junk = tmp_path / 'junk.onnx'
    junk.write_bytes(b'not a protobuf at all' * 10)
    with pytest.raises(CheckpointError, match=r'junk\.onnx: not a readable ONNX file'):
        onnx_model.read_record(junk)
    plain = tmp_path / 'plain.onnx'
    _plain_onnx(plain)
    with pytest.raises(CheckpointError, match=r'plain\.onnx: not a riskmonitor_ros ONNX export'):
        RiskScorer(plain, backend='onnxruntime')
    # An export whose record says another token width than its graph takes.
    proto = onnx.load(str(bundled))
    for prop in proto.metadata_props:
        if prop.key == onnx_model.PREFIX + 'config':
            prop.value = json.dumps({**json.loads(prop.value), 'd': 128})
    forged = tmp_path / 'forged.onnx'
    onnx.save(proto, str(forged))
    with pytest.raises(CheckpointError, match=r'forged\.onnx: input plan_token has shape'):
        onnx_model.read_record(forged)
    with pytest.raises(CheckpointError, match='runs under backend onnxruntime'):
        RiskScorer(bundled, backend='torch')
    with pytest.raises(ValueError, match='precision must be one of'):
        RiskScorer(bundled, backend='onnxruntime', precision='bf16')
    assert cli_main(['export', str(DEFAULT_CHECKPOINT), '--onnx', str(bundled)]) == 1  # exists


def test_the_scoring_graph_equals_predict_all_for_every_calibration_map():
    model, record = load_checkpoint(DEFAULT_CHECKPOINT)
    rng = np.random.default_rng(3)
    inputs = [torch.from_numpy(x) for x in _batch(rng, 6, 11, pad=0.3)]
    folded = inference_model(model, 'fp32')
    for kind, params in (('identity', {}), ('platt', {'a': 0.8, 'b': -0.3}),
                         ('isotonic', record.calibration.params), ('none', None)):
        if kind == 'none':
            model.calibration = folded.calibration = None
        else:
            calibration = record.calibration
            calibration.kind, calibration.params = kind, params
            model.calibration = folded.calibration = calibration
        with torch.inference_mode():
            got, want = ScoringGraph(model)(*inputs), predict_all(folded, *inputs)
        for g, w in zip(got, want):
            torch.testing.assert_close(g, w, atol=1e-6, rtol=0, msg=kind)
