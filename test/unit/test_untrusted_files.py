"""Untrusted checkpoints and bags: what they declare is checked before it is read or allocated,
and loading one never runs code."""
import json
import os
import struct
import time

import pytest
from safetensors.torch import save_file
import torch

from riskmonitor_ros import bag, checkpoint, synthetic
from riskmonitor_ros.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from riskmonitor_ros.model import build_model, ModelConfig

_MAGIC = b'\x89MCAP0\r\n'


def _small_checkpoint(path):
    torch.manual_seed(0)
    cfg = ModelConfig(d=16, n_modes=3, n_members=2, n_heads=4, ffn_dim=16, hidden_dim=8)
    save_checkpoint(path, build_model(cfg), 0.5)
    return path


def test_a_safetensors_header_over_the_limit_or_past_the_end_is_not_read(tmp_path):
    path = _small_checkpoint(tmp_path / 'ok.safetensors')
    data = bytearray(path.read_bytes())
    for declared in (2**40, checkpoint.MAX_HEADER_BYTES + 1, len(data)):
        bad = tmp_path / f'h{declared}.safetensors'
        bad.write_bytes(struct.pack('<Q', declared) + bytes(data[8:]))
        with pytest.raises(CheckpointError, match='not read') as err:
            checkpoint.read_checkpoint_info(bad)
        assert str(bad) in str(err.value) and '\n' not in str(err.value)


def test_a_record_claiming_a_huge_model_allocates_nothing(tmp_path):
    # The record says d = 65536 with 64 members (hundreds of GB of weights); the tensors are a
    # small model's. The shapes are compared on the meta device: refused at once.
    small = _small_checkpoint(tmp_path / 'small.safetensors')
    model, _ = load_checkpoint(small)
    meta = checkpoint.safe_open(str(small), framework='pt').metadata()
    huge = ModelConfig(d=65536, n_modes=3, n_members=64, n_heads=4, ffn_dim=65536,
                       hidden_dim=65536)
    meta = {**meta, 'config': json.dumps(huge.to_dict())}
    path = tmp_path / 'huge.safetensors'
    save_file({k: v.contiguous() for k, v in model.state_dict().items()}, str(path), meta)
    start = time.perf_counter()
    with pytest.raises(CheckpointError, match='do not match the recorded architecture'):
        load_checkpoint(path)
    assert time.perf_counter() - start < 10.0


def _summary_chunk_index(data):
    """Return the offset of the first ChunkIndex record (opcode 0x08) of the summary."""
    summary_start = struct.unpack_from('<Q', data, len(data) - 8 - 20)[0]
    at = summary_start
    while at < len(data) - 8 - 29:
        opcode, length = data[at], struct.unpack_from('<Q', data, at + 1)[0]
        if opcode == 0x08:
            return at, length
        at += 9 + length
    raise AssertionError('no chunk index')


@pytest.fixture
def small_bag(tmp_path):
    path = tmp_path / 'drive'
    synthetic.write_bag(path, synthetic.SyntheticSpec(d=8, sequences=2, frames_per_sequence=4))
    return path


def test_a_chunk_that_declares_too_much_is_refused_unread(small_bag):
    (mcap,) = bag.read_info(small_bag).mcap_paths
    data = bytearray(mcap.read_bytes())
    at, length = _summary_chunk_index(data)
    struct.pack_into('<Q', data, at + 9 + length - 8, 2**40)  # uncompressed_size
    struct.pack_into('<I', data, len(data) - 8 - 4, 0)  # summary CRC 0: not checked
    mcap.write_bytes(bytes(data))
    with pytest.raises(bag.BagError, match='1099511627776 uncompressed bytes, over the'):
        list(bag.iter_frames(small_bag))
    struct.pack_into('<Q', data, at + 9 + length - 8, 100)
    struct.pack_into('<Q', data, at + 9 + 24, 2**40)  # chunk_length
    mcap.write_bytes(bytes(data))
    with pytest.raises(bag.BagError, match='past the end of the'):
        list(bag.iter_frames(small_bag))


def test_a_truncated_file_read_linearly_refuses_a_huge_chunk_too(small_bag):
    (mcap,) = bag.read_info(small_bag).mcap_paths
    data = bytearray(mcap.read_bytes())
    at = data.index(b'\x06', len(_MAGIC))  # the first chunk record (opcode 0x06)
    struct.pack_into('<Q', data, at + 9 + 16, 2**40)  # its uncompressed_size
    summary_start = struct.unpack_from('<Q', data, len(data) - 8 - 20)[0]
    mcap.write_bytes(bytes(data[:summary_start]))  # no summary, no footer: read linearly
    with pytest.raises(bag.BagError, match='over the'):
        list(bag.iter_frames(small_bag, allow_truncated=True))


def test_metadata_that_is_huge_points_outside_or_holds_code_is_refused(small_bag, tmp_path):
    meta = small_bag / 'metadata.yaml'
    text = meta.read_text()
    name = bag.read_info(small_bag).mcap_paths[0].name
    meta.write_text(text.replace(f'- {name}', '- ../../etc/passwd'))
    with pytest.raises(bag.BagError, match='outside the bag directory'):
        bag.read_info(small_bag)
    marker = tmp_path / 'ran'
    meta.write_text(f'!!python/object/apply:os.system ["touch {marker}"]\n' + text)
    with pytest.raises(bag.BagError, match='malformed rosbag2 metadata'):
        bag.read_info(small_bag)
    assert not marker.exists()  # yaml.safe_load: a tag is an error, never code run
    with open(meta, 'wb') as f:
        f.truncate(bag.MAX_METADATA_BYTES + 1)
    with pytest.raises(bag.BagError, match='over the 16777216 byte limit'):
        bag.read_info(small_bag)


def test_checkpoints_are_read_without_pickle(tmp_path):
    # A torch.save (pickle) file under the checkpoint's name is refused, and its code not run.
    marker = tmp_path / 'ran'

    class Payload:
        def __reduce__(self):
            return (os.system, (f'touch {marker}',))
    path = tmp_path / 'evil.safetensors'
    torch.save({'x': Payload()}, path)
    with pytest.raises(CheckpointError):
        load_checkpoint(path)
    assert not marker.exists()
