import json
import struct

import pytest
from safetensors.torch import save_file
import torch

from riskmonitor_ros.checkpoint import (CheckpointError, load_checkpoint, read_checkpoint_info,
                                        save_checkpoint)
from riskmonitor_ros.model import build_model, ModelConfig, predict_risk

TINY = ModelConfig(d=16, n_modes=3, n_members=2, n_heads=4, ffn_dim=32, hidden_dim=16)


@pytest.fixture
def saved(tmp_path):
    torch.manual_seed(0)
    model = build_model(TINY).eval()
    path = tmp_path / 'ckpt.safetensors'
    save_checkpoint(path, model, 0.42, {'validation': {'ap': 0.5}, 'data': {'frames': 7}})
    return model, path


def _rewrite_header(path, edit):
    raw = path.read_bytes()
    (n,) = struct.unpack('<Q', raw[:8])
    header = json.loads(raw[8:8 + n])
    edit(header)
    new = json.dumps(header).encode()
    path.write_bytes(struct.pack('<Q', len(new)) + new + raw[8 + n:])


def test_round_trip_rebuilds_the_same_model_from_the_file_alone(saved):
    model, path = saved
    loaded, record = load_checkpoint(path)
    assert record.config == TINY and record.threshold == pytest.approx(0.42)
    assert record.info['validation']['ap'] == 0.5
    x = (torch.randn(3, 16), torch.randn(3, 2, 3, 16), torch.ones(3, 2, dtype=torch.bool))
    assert torch.equal(predict_risk(model, *x)[0], predict_risk(loaded, *x)[0])
    assert read_checkpoint_info(path).config == TINY


def test_tampered_weights_are_refused(saved):
    _, path = saved
    raw = bytearray(path.read_bytes())
    raw[-3] ^= 0xFF
    path.write_bytes(bytes(raw))
    with pytest.raises(CheckpointError, match='SHA-256'):
        load_checkpoint(path)


def test_tampered_architecture_is_refused(saved):
    _, path = saved

    def more_modes(header):
        config = json.loads(header['__metadata__']['config'])
        config['n_modes'] = 4
        header['__metadata__']['config'] = json.dumps(config)
    _rewrite_header(path, more_modes)
    with pytest.raises(CheckpointError, match='fuser_in.weight has shape'):
        load_checkpoint(path)


def test_bad_threshold_and_format_are_refused(saved):
    _, path = saved
    _rewrite_header(path, lambda h: h['__metadata__'].update(threshold='1.5'))
    with pytest.raises(CheckpointError, match='threshold'):
        load_checkpoint(path)
    _rewrite_header(path, lambda h: h['__metadata__'].update(format_version='9'))
    with pytest.raises(CheckpointError, match='version'):
        load_checkpoint(path)


def test_truncated_garbage_and_foreign_files_are_refused(saved, tmp_path):
    _, path = saved
    truncated = tmp_path / 'truncated.safetensors'
    truncated.write_bytes(path.read_bytes()[:len(path.read_bytes()) // 2])
    with pytest.raises(CheckpointError, match='truncated.safetensors: not a readable'):
        load_checkpoint(truncated)
    garbage = tmp_path / 'garbage.safetensors'
    garbage.write_bytes(b'\x00' * 100)
    with pytest.raises(CheckpointError, match='not a readable'):
        load_checkpoint(garbage)
    foreign = tmp_path / 'foreign.safetensors'
    save_file({'w': torch.zeros(2)}, str(foreign))
    with pytest.raises(CheckpointError, match='not a riskmonitor_ros checkpoint'):
        load_checkpoint(foreign)
    with pytest.raises(CheckpointError, match='no such'):
        load_checkpoint(tmp_path / 'missing.safetensors')
