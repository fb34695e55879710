"""Reading a bag in parts (bag_parts) and scoring it in worker processes (scoring_pool) give
exactly what reading it whole gives, on bags whose frames are cut by chunk edges."""
import numpy as np
import pytest
import torch

from riskmonitor_ros import bag, bag_parts, brake, bag_scoring, scoring_workers, synthetic
from riskmonitor_ros.checkpoint import save_checkpoint, load_checkpoint
from riskmonitor_ros.model import build_model, ModelConfig

D = 32
PLAN, MOTION, LOSS = bag.TOKEN_TOPICS


def _frames(seed=0):
    spec = synthetic.SyntheticSpec(d=D, sequences=6, frames_per_sequence=10, seed=seed)
    return list(synthetic.generate_frames(spec))


def _write(path, messages, chunk_size=6000):
    """Write (stamp, topic, array) messages in order, in small chunks that cut frames, logged
    in that order (as a recorder logs arrivals)."""
    with bag.BagWriter(path, custom_data={bag.META_N_MODES: '6'},
                       chunk_size=chunk_size) as writer:
        for k, (stamp, topic, array) in enumerate(messages):
            writer.write_array(topic, array, stamp, log_time_ns=10**18 + k * 10**6)
    return path


def _in_order(frames):
    return [(stamp, topic, array) for stamp, tensors in frames for topic, array in
            tensors.items()]


@pytest.fixture(scope='module')
def model(tmp_path_factory):
    torch.manual_seed(0)
    path = tmp_path_factory.mktemp('parts') / 'rm.safetensors'
    save_checkpoint(path, build_model(ModelConfig(d=D, n_modes=6, n_members=3, n_heads=4,
                                                  ffn_dim=32, hidden_dim=16)), 0.5)
    return load_checkpoint(path)[0]


def _whole_and_parts(model, path, workers):
    settings = brake.BrakeSettings(threshold=0.45, min_hold_s=0.3)
    whole = bag_scoring.score_bag(model, path, settings, 8, 'fp32')
    parted = scoring_workers.score_bags(model, [path], settings, 8, 'fp32', workers=workers)[0]
    return whole, parted


def _assert_same(whole, parted):
    for name in ('stamp_ns', 'sequence', 'n_agents', 'brake'):
        np.testing.assert_array_equal(getattr(whole, name), getattr(parted, name), name)
    # the same frames; other batches pad to other agent counts, so GEMMs round a little apart
    np.testing.assert_allclose(whole.risk, parted.risk, atol=1e-6, rtol=0)
    np.testing.assert_allclose(whole.member_risk, parted.member_risk, atol=1e-6, rtol=0)
    np.testing.assert_array_equal(whole.collision_loss, parted.collision_loss)
    assert whole.report == parted.report


def test_chunk_ranges_cover_the_chunks_in_order(tmp_path):
    path = _write(tmp_path / 'b', _in_order(_frames()))
    ranges = bag_parts.chunk_ranges(path, 3)
    assert len(ranges) == 3 and ranges[0].start == 0
    assert all(a.stop == b.start and a.stop - a.start >= 2 for a, b in zip(ranges, ranges[1:]))
    assert bag_parts.chunk_ranges(path, 1) is None
    assert bag_parts.chunk_ranges(path, 10_000) is None  # too few chunks for so many parts
    # frames read part by part, plus the stitched halves, are the frames read whole
    parts = []
    for r in ranges:
        leftovers = []
        stamps = [f.stamp_ns for f in bag.iter_frames(path, chunk_range=r, leftovers=leftovers)]
        parts.append(bag_parts.Part(np.array(stamps, np.int64), leftovers))
    stitched = bag_parts.stitch(parts, set(bag.TOKEN_TOPICS))
    assert any(stitched.inserts)  # the small chunks did cut frames
    order = []
    for part, inserts in zip(parts, stitched.inserts):
        stamps = list(part.stamps)
        for position, frame in reversed(inserts):
            stamps.insert(position, frame.stamp_ns)
        order += stamps
    assert order == [f.stamp_ns for f in bag.iter_frames(path)]


@pytest.mark.parametrize('workers', [2, 3])
def test_parts_score_like_the_whole_bag(model, tmp_path, workers):
    path = _write(tmp_path / 'b', _in_order(_frames()))
    whole, parted = _whole_and_parts(model, path, workers)
    assert whole.risk.size == 60
    _assert_same(whole, parted)


def test_incomplete_and_interleaved_frames_across_edges(model, tmp_path):
    messages = _in_order(_frames(seed=1))
    # two frames whose messages interleave: the second completes before the first
    i = 3 * 20
    messages[i:i + 6] = [messages[i + 3], messages[i], messages[i + 4], messages[i + 1],
                         messages[i + 5], messages[i + 2]]
    del messages[40]  # a frame without its motion tokens
    del messages[8]  # and one without its label
    for chunk_size in (3000, 6000, 20000):
        path = _write(tmp_path / f'b{chunk_size}', messages, chunk_size)
        assert any(_stitch_parts(path, 2).inserts)  # frames were cut and joined
        whole, parted = _whole_and_parts(model, path, 2)
        assert whole.report.incomplete_frames == 2
        _assert_same(whole, parted)


def _stitch_parts(path, parts):
    """Return bag_parts.stitch of the bag read in `parts` parts."""
    read = []
    for r in bag_parts.chunk_ranges(path, parts):
        leftovers = []
        stamps = [f.stamp_ns for f in bag.iter_frames(path, chunk_range=r, leftovers=leftovers)]
        read.append(bag_parts.Part(np.array(stamps, np.int64), leftovers))
    return bag_parts.stitch(read, set(bag.TOKEN_TOPICS))


def test_a_topic_twice_across_an_edge_falls_back_to_reading_whole(model, tmp_path):
    frames = _frames(seed=2)
    refused = []
    for k in range(len(frames)):  # each frame in turn is sent again before its label
        messages = _in_order(frames)
        stamp, tensors = frames[k]
        messages[3 * k + 2:3 * k + 2] = [(stamp, PLAN, tensors[PLAN] + 1.0),  # these count
                                         (stamp, MOTION, tensors[MOTION] + 1.0)]
        path = _write(tmp_path / f'b{k}', messages, 3000)
        if _stitch_parts(path, 2) is None:
            refused.append(path)
    assert 0 < len(refused) < len(frames)  # the first sending ended a part
    _assert_same(*_whole_and_parts(model, refused[0], 2))
    # and stitch refuses a part that completes a stamp another part holds messages of
    part = bag_parts.Part(np.array([5], np.int64), [])
    held = bag_parts.Part(np.zeros(0, np.int64), [(5, [(PLAN, np.zeros((1, D)), 0, 0)])])
    assert bag_parts.stitch([held, part], set(bag.TOKEN_TOPICS)) is None


def test_unsplittable_bags_are_scored_whole(model, tmp_path):
    path = _write(tmp_path / 'one_chunk', _in_order(_frames()), chunk_size=10**8)
    assert bag_parts.chunk_ranges(path, 2) is None
    _assert_same(*_whole_and_parts(model, path, 2))
