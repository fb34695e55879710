"""Token bags: rosbag2 Jazzy layout, round trips, independent readers and damaged files."""
import importlib.util
from pathlib import Path

from mcap.reader import make_reader
from mcap.writer import Writer
from mcap_ros2._dynamic import serialize_dynamic
from mcap_ros2.decoder import DecoderFactory
import numpy as np
import pytest
import yaml

from riskmonitor_ros import bag, tokens
from riskmonitor_ros.bag import (BagError, BagWriter, COLLISION_LOSS_TOPIC, IMAGE_TYPE,
                                 MOTION_TOKENS_TOPIC, PLAN_TOKEN_TOPIC)

ROOT = Path(__file__).resolve().parents[2]
D = 16
N_MODES = 6
AGENTS = (3, 0, 1, 5, 2, 0, 4, 1, 3, 2)
T0 = 1_700_000_000_000_000_000
DT = 100_000_000
CUSTOM = {'planner': 'toy-planner v1', 'd': str(D), 'n_modes': str(N_MODES)}


def _frames(agents=AGENTS, seed=0):
    rng = np.random.default_rng(seed)
    return [(T0 + i * DT + 17, {
        PLAN_TOKEN_TOPIC: rng.standard_normal((1, D)).astype(np.float32),
        MOTION_TOKENS_TOPIC: rng.standard_normal((n * N_MODES, D)).astype(np.float32),
        COLLISION_LOSS_TOPIC: rng.random((1, 1)).astype(np.float32),
    }) for i, n in enumerate(agents)]


def _write(path, frames, **kwargs):
    with BagWriter(path, custom_data=CUSTOM, **kwargs) as writer:
        for stamp, tensors in frames:
            writer.write_frame(stamp, tensors)
    return path


@pytest.fixture
def frames():
    return _frames()


@pytest.fixture
def bag_dir(tmp_path, frames):
    return _write(tmp_path / 'tokens', frames)


def _assert_frames_equal(got, expected):
    assert [f.stamp_ns for f in got] == [stamp for stamp, _ in expected]
    for frame, (_, tensors) in zip(got, expected):
        assert frame.tensors.keys() == tensors.keys()
        for topic, array in tensors.items():
            assert frame.tensors[topic].dtype == np.float32
            np.testing.assert_array_equal(frame.tensors[topic], array)


def test_frames_round_trip_exactly(bag_dir, frames):
    report = bag.ReadReport()
    got = list(bag.iter_frames(bag_dir, report=report))
    _assert_frames_equal(got, frames)
    assert (report.frames, report.incomplete_frames, report.missing) == (len(frames), 0, {})
    assert report.messages == 3 * len(frames) and not report.truncated
    assert got[1].tensors[MOTION_TOKENS_TOPIC].shape == (0, D)


@pytest.mark.parametrize('compression', ['lz4', 'none'])
def test_every_chunk_compression_round_trips(tmp_path, frames, compression):
    path = _write(tmp_path / compression, frames, compression=compression)
    _assert_frames_equal(list(bag.iter_frames(path)), frames)
    with open(path / f'{compression}_0.mcap', 'rb') as f:
        chunks = make_reader(f).get_summary().chunk_indexes
    assert chunks and {c.compression for c in chunks} == {'' if compression == 'none'
                                                          else compression}
    with pytest.raises(ValueError, match='compression must be one of'):
        BagWriter(tmp_path / 'bad', compression='gzip')


def test_bag_layout_and_metadata_v9(bag_dir, frames):
    assert sorted(p.name for p in bag_dir.iterdir()) == ['metadata.yaml', 'tokens_0.mcap']
    meta = yaml.safe_load((bag_dir / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['version'] == 9 and meta['storage_identifier'] == 'mcap'
    assert meta['ros_distro'] == 'jazzy'
    assert (meta['compression_format'], meta['compression_mode']) == ('', '')
    assert meta['message_count'] == 3 * len(frames)
    start, end = frames[0][0], frames[-1][0]
    assert meta['starting_time'] == {'nanoseconds_since_epoch': start}
    assert meta['duration'] == {'nanoseconds': end - start}
    assert meta['relative_file_paths'] == ['tokens_0.mcap']
    assert meta['files'] == [{'path': 'tokens_0.mcap', 'starting_time': meta['starting_time'],
                              'duration': meta['duration'], 'message_count': 3 * len(frames)}]
    assert meta['custom_data'] == CUSTOM
    topics = {t['topic_metadata']['name']: t for t in meta['topics_with_message_count']}
    assert set(topics) == set(bag.TOKEN_TOPICS)
    for entry in topics.values():
        topic = entry['topic_metadata']
        assert entry['message_count'] == len(frames)
        assert topic['type'] == IMAGE_TYPE and topic['serialization_format'] == 'cdr'
        assert topic['type_description_hash'] == bag.TYPE_HASHES[IMAGE_TYPE]
        [qos] = topic['offered_qos_profiles']  # v9: a YAML list, policies by name
        assert (qos['history'], qos['reliability'], qos['durability'], qos['liveliness']) == (
            'keep_last', 'reliable', 'volatile', 'automatic')
        for key in ('deadline', 'lifespan', 'liveliness_lease_duration'):
            assert set(qos[key]) == {'sec', 'nsec'}
        assert qos['avoid_ros_namespace_conventions'] is False
    assert '&id' not in (bag_dir / 'metadata.yaml').read_text()


def test_read_info_and_custom_data(bag_dir, frames):
    for source in (bag_dir, bag_dir / 'tokens_0.mcap'):
        info = bag.read_info(source)
        assert info.custom_data == CUSTOM
        assert info.topics == {t: IMAGE_TYPE for t in bag.TOKEN_TOPICS}
        assert info.message_counts == {t: len(frames) for t in bag.TOKEN_TOPICS}
        assert (info.start_ns, info.end_ns) == (frames[0][0], frames[-1][0])
        assert info.mcap_paths == [bag_dir / 'tokens_0.mcap']
    (bag_dir / 'metadata.yaml').unlink()
    assert bag.read_info(bag_dir).custom_data == CUSTOM  # from the 'rosbag2' MCAP record


def test_mcap_reads_independently(bag_dir, frames):
    with open(bag_dir / 'tokens_0.mcap', 'rb') as stream:
        reader = make_reader(stream, validate_crcs=True, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == 'ros2'
        summary = reader.get_summary()
        assert summary.statistics.message_count == 3 * len(frames)
        assert {c.compression for c in summary.chunk_indexes} == {'zstd'}
        [schema] = summary.schemas.values()
        assert (schema.name, schema.encoding) == (IMAGE_TYPE, 'ros2msg')
        text = schema.data.decode()
        assert text == bag.load_schema(IMAGE_TYPE)
        assert text.startswith('# This message contains an uncompressed image')
        assert '\n' + '=' * 80 + '\nMSG: std_msgs/Header\n' in text
        assert '\n' + '=' * 80 + '\nMSG: builtin_interfaces/Time\n' in text
        for channel in summary.channels.values():
            assert channel.message_encoding == 'cdr'
            assert channel.metadata['topic_type_hash'] == bag.TYPE_HASHES[IMAGE_TYPE]
            [qos] = yaml.safe_load(channel.metadata['offered_qos_profiles'])
            assert qos == bag.DEFAULT_QOS[0]
        [record] = [m for m in reader.iter_metadata() if m.name == 'rosbag2']
        serialized = yaml.safe_load(record.metadata['serialized_metadata'])
        assert serialized['version'] == 9 and serialized['message_count'] == 3 * len(frames)
        expected = {(stamp, topic): a for stamp, tensors in frames for topic, a in tensors.items()}
        seen = 0
        for _, channel, message, msg in reader.iter_decoded_messages():
            stamp = tokens.stamp_to_ns(msg.header.stamp)
            assert message.log_time == stamp and msg.encoding == '32FC1'
            array = np.frombuffer(msg.data, '<f4').reshape(msg.height, msg.width)
            np.testing.assert_array_equal(array, expected[stamp, channel.topic])
            seen += 1
        assert seen == len(expected)


def _layouts(tmp_path):
    """Return {name: (bag dir, chunks overlap in time)} of the layouts a reader meets."""
    frames = _frames(agents=[1, 0, 3, 2, 5, 0, 4, 1, 2, 3] * 4)
    layouts = {}
    path = _write(tmp_path / 'many_chunks', frames, chunk_size=4096)  # a frame per few chunks
    layouts['many_chunks'] = path, False
    path = tmp_path / 'shuffled'
    with BagWriter(path, custom_data=CUSTOM) as writer:  # one chunk, out of log-time order
        for i, (stamp, tensors) in reversed(list(enumerate(frames))):
            for topic, array in tensors.items():
                if not (i == 3 and topic == COLLISION_LOSS_TOPIC):
                    writer.write_array(topic, array, stamp)
    layouts['shuffled'] = path, False
    path = tmp_path / 'overlapping'
    with BagWriter(path, custom_data=CUSTOM, chunk_size=4096) as writer:
        for stamp, tensors in reversed(frames):  # later chunks hold earlier times
            writer.write_frame(stamp, tensors)
    layouts['overlapping'] = path, True
    return layouts


def _chunks_overlap(mcap_path):
    with open(mcap_path, 'rb') as stream:
        chunks = sorted(make_reader(stream).get_summary().chunk_indexes,
                        key=lambda c: c.chunk_start_offset)
    return any(b.message_start_time < a.message_end_time for a, b in zip(chunks, chunks[1:]))


def _plain_messages(mcap_path, topics):
    """Yield (channel, message, decoded) through mcap's own log-time merge, one by one."""
    with open(mcap_path, 'rb') as stream:
        reader = make_reader(stream, validate_crcs=True, decoder_factories=[DecoderFactory()])
        for _, channel, message, decoded in reader.iter_decoded_messages(topics=topics):
            yield channel, message, decoded


def test_indexed_reading_keeps_mcaps_log_time_order(tmp_path):
    for name, (path, overlap) in _layouts(tmp_path).items():
        mcap_path = path / f'{name}_0.mcap'
        assert _chunks_overlap(mcap_path) == overlap  # both of bag.py's paths are exercised
        for topics in (None, [MOTION_TOKENS_TOPIC, PLAN_TOKEN_TOPIC]):
            got = [(m.topic, m.log_time_ns, m.data) for m in bag.iter_raw(path, topics)]
            plain = _plain_messages(mcap_path, topics)
            assert got == [(c.topic, m.log_time, m.data) for c, m, _ in plain], name


def test_frames_equal_a_plain_per_message_decode(tmp_path):
    for name, (path, _) in _layouts(tmp_path).items():
        for require in (None, {PLAN_TOKEN_TOPIC, MOTION_TOKENS_TOPIC}):
            report, plain_report = bag.ReadReport(), bag.ReadReport()
            got = list(bag.iter_frames(path, require=require, report=report))
            messages = ((path, c.topic, msg) for c, _, msg in _plain_messages(
                path / f'{name}_0.mcap', bag.TOKEN_TOPICS))
            plain = list(bag.group_frames(path, messages, bag.TOKEN_TOPICS, require,
                                          plain_report))
            assert [f.stamp_ns for f in got] == [f.stamp_ns for f in plain] and got, name
            for a, b in zip(got, plain):
                assert a.tensors.keys() == b.tensors.keys()
                for topic in a.tensors:
                    assert a.tensors[topic].dtype == np.float32
                    np.testing.assert_array_equal(a.tensors[topic], b.tensors[topic])
            plain_report.messages = report.messages  # group_frames does not count messages
            assert report == plain_report
            assert report.incomplete_frames == (name == 'shuffled' and require is None)


def test_rosbags_reads_bag_directory(bag_dir, frames):
    pytest.importorskip('rosbags')
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import get_typestore, Stores

    typestore = get_typestore(Stores.ROS2_JAZZY)
    expected = {(stamp, topic): a for stamp, tensors in frames for topic, a in tensors.items()}
    with Reader(bag_dir) as reader:
        assert reader.message_count == len(expected)
        assert {c.topic for c in reader.connections} == set(bag.TOKEN_TOPICS)
        for connection in reader.connections:
            assert connection.digest == bag.TYPE_HASHES[IMAGE_TYPE]
            [qos] = connection.ext.offered_qos_profiles
            assert qos.reliability.name == 'RELIABLE' and qos.depth == 10
        count = 0
        for connection, timestamp, raw in reader.messages():
            msg = typestore.deserialize_cdr(raw, connection.msgtype)
            stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            assert timestamp == stamp
            array = np.frombuffer(msg.data, '<f4').reshape(msg.height, msg.width)
            np.testing.assert_array_equal(array, expected[stamp, connection.topic])
            count += 1
        assert count == len(expected)


def test_type_hashes_match_rosbags():
    pytest.importorskip('rosbags')
    from rosbags.typesys import get_typestore, Stores

    typestore = get_typestore(Stores.ROS2_JAZZY)
    for msg_type, rihs01 in bag.TYPE_HASHES.items():
        assert typestore.hash_rihs01(msg_type) == rihs01


def test_schema_files_are_generated_and_current():
    assert (ROOT / 'msg_schemas').resolve() == bag.SCHEMA_DIR
    spec = importlib.util.spec_from_file_location('gen', ROOT / 'scripts' / 'gen_msg_schemas.py')
    gen = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(gen)
    dirs = gen.share_dirs([])
    if not any((d / 'sensor_msgs' / 'msg' / 'Image.msg').is_file() for d in dirs):
        pytest.skip('no ROS share/ directory with the .msg files')
    for msg_type in gen.TYPES:
        assert gen.full_text(dirs, msg_type) == bag.load_schema(msg_type)
        assert gen.type_hash(dirs, msg_type) == bag.TYPE_HASHES[msg_type]


def test_incomplete_frames_are_counted_not_yielded(tmp_path, frames):
    path = tmp_path / 'partial'
    with BagWriter(path) as writer:
        for i, (stamp, tensors) in enumerate(frames):
            drop = {2: (COLLISION_LOSS_TOPIC,), 5: (PLAN_TOKEN_TOPIC, MOTION_TOKENS_TOPIC),
                    9: (COLLISION_LOSS_TOPIC,)}.get(i, ())
            writer.write_frame(stamp, {t: a for t, a in tensors.items() if t not in drop})
    report = bag.ReadReport()
    got = list(bag.iter_frames(path, report=report))
    _assert_frames_equal(got, [f for i, f in enumerate(frames) if i not in (2, 5, 9)])
    assert (report.frames, report.incomplete_frames) == (7, 3)
    assert report.missing == {COLLISION_LOSS_TOPIC: 2, PLAN_TOKEN_TOPIC: 1,
                              MOTION_TOKENS_TOPIC: 1}
    report = bag.ReadReport()
    got = list(bag.iter_frames(path, require=(MOTION_TOKENS_TOPIC,), report=report))
    assert [f.stamp_ns for f in got] == [s for i, (s, _) in enumerate(frames) if i != 5]
    assert report.incomplete_frames == 1 and report.missing == {MOTION_TOKENS_TOPIC: 1}


def test_frame_is_emitted_when_required_topics_arrive(tmp_path, frames):
    path = tmp_path / 'order'
    with BagWriter(path) as writer:
        for stamp, tensors in frames[:3]:
            writer.write_array(PLAN_TOKEN_TOPIC, tensors[PLAN_TOKEN_TOPIC], stamp)
        for stamp, tensors in frames[:3]:
            writer.write_array(MOTION_TOKENS_TOPIC, tensors[MOTION_TOKENS_TOPIC], stamp,
                               log_time_ns=stamp + 10 * DT)
    report = bag.ReadReport()
    got = list(bag.iter_frames(path, topics=(PLAN_TOKEN_TOPIC, MOTION_TOKENS_TOPIC),
                               require={PLAN_TOKEN_TOPIC}, report=report))
    assert [set(f.tensors) for f in got] == [{PLAN_TOKEN_TOPIC}] * 3
    assert report.incomplete_frames == 0  # late optional tensors of emitted frames are dropped


def test_too_many_pending_stamps_is_not_a_token_bag(tmp_path, frames, monkeypatch):
    monkeypatch.setattr(bag, 'MAX_PENDING_STAMPS', 4)
    path = tmp_path / 'plans'
    with BagWriter(path) as writer:
        for stamp, tensors in frames:
            writer.write_array(PLAN_TOKEN_TOPIC, tensors[PLAN_TOKEN_TOPIC], stamp)
    with pytest.raises(BagError, match='not a token bag'):
        list(bag.iter_frames(path))
    assert len(list(bag.iter_frames(path, require=[PLAN_TOKEN_TOPIC]))) == len(frames)


def _truncate(bag_dir, fraction=0.6):
    path = bag_dir / f'{bag_dir.name}_0.mcap'
    data = path.read_bytes()
    path.write_bytes(data[:int(len(data) * fraction)])
    return path


@pytest.mark.parametrize('keep_metadata', [True, False])
def test_truncated_file(tmp_path, frames, keep_metadata):
    bag_dir = _write(tmp_path / 'killed', frames, chunk_size=2048)
    mcap_path = _truncate(bag_dir)
    if not keep_metadata:  # a killed writer leaves no metadata.yaml
        (bag_dir / 'metadata.yaml').unlink()
        with pytest.raises(BagError, match='truncated'):
            bag.read_info(bag_dir)
    with pytest.raises(BagError, match=r'killed_0\.mcap.*truncated .*after \d+ readable'):
        list(bag.iter_frames(bag_dir))
    report = bag.ReadReport()
    got = list(bag.iter_frames(bag_dir, allow_truncated=True, report=report))
    assert 0 < len(got) < len(frames)
    _assert_frames_equal(got, frames[:len(got)])
    assert report.truncated and str(mcap_path) in report.truncation_error
    assert report.incomplete_frames <= 1
    report = bag.ReadReport()
    messages = list(bag.iter_messages(mcap_path, allow_truncated=True, report=report))
    assert report.truncated and report.messages == len(messages) >= 3 * len(got)


def test_what_a_writer_flushed_is_readable_while_it_still_writes(tmp_path, frames):
    """A writer killed at any moment leaves what it wrote before its last flush()."""
    writer = BagWriter(tmp_path / 'live', chunk_size=1 << 20)  # no chunk fills by itself
    assert list(bag.iter_frames(tmp_path / 'live', allow_truncated=True)) == []  # header only
    half = len(frames) // 2
    for stamp, tensors in frames[:half]:
        writer.write_frame(stamp, tensors)
    writer.flush()
    for stamp, tensors in frames[half:]:
        writer.write_frame(stamp, tensors)  # in the chunk in flight: not on disk yet
    _assert_frames_equal(list(bag.iter_frames(tmp_path / 'live', allow_truncated=True)),
                         frames[:half])
    writer.close()
    _assert_frames_equal(list(bag.iter_frames(tmp_path / 'live')), frames)


def test_an_abandoned_writer_keeps_its_flushed_chunks(tmp_path, frames):
    writer = BagWriter(tmp_path / 'full')
    for stamp, tensors in frames[:3]:
        writer.write_frame(stamp, tensors)
    writer.flush()
    writer.write_frame(*frames[3])
    writer.abandon()  # as after a failed write: no summary, no metadata.yaml
    writer.abandon()
    assert not (tmp_path / 'full' / 'metadata.yaml').exists()
    with pytest.raises(BagError, match='truncated'):
        list(bag.iter_frames(tmp_path / 'full'))
    _assert_frames_equal(list(bag.iter_frames(tmp_path / 'full', allow_truncated=True)),
                         frames[:3])  # the frame in the chunk in flight is lost
    with pytest.raises(BagError, match='writer closed'):
        writer.write_frame(*frames[4])


def test_a_schema_that_does_not_parse_is_one_error_and_nothing_on_stderr(tmp_path, capsys):
    mcap_path = tmp_path / 'schema.mcap'
    with open(mcap_path, 'wb') as stream:
        writer = Writer(stream)
        writer.start(profile='ros2')
        schema = writer.register_schema(IMAGE_TYPE, 'ros2msg',
                                        bag.load_schema(IMAGE_TYPE).replace(
                                            'uint32 height', 'uint32 !eight').encode())
        channel = writer.register_channel(PLAN_TOKEN_TOPIC, 'cdr', schema)
        writer.add_message(channel, 1, b'\x00' * 64, 1)
        writer.finish()
    capsys.readouterr()
    with pytest.raises(BagError, match=r"schema\.mcap: topic /planner/plan_token: its schema "
                                       r"'sensor_msgs/msg/Image' does not parse"):
        list(bag.iter_messages(mcap_path))
    assert capsys.readouterr() == ('', '')  # the parser's own complaint stays out


def test_garbage_and_missing_files(tmp_path):
    garbage = tmp_path / 'garbage.mcap'
    garbage.write_bytes(np.random.default_rng(1).bytes(4096))
    for call in (bag.read_info, lambda p: list(bag.iter_messages(p))):
        with pytest.raises(BagError, match=r'garbage\.mcap.*not an MCAP file'):
            call(garbage)
    (tmp_path / 'empty.mcap').write_bytes(b'')
    with pytest.raises(BagError, match='empty.mcap: empty file'):
        list(bag.iter_messages(tmp_path / 'empty.mcap'))
    (tmp_path / 'nobag').mkdir()
    with pytest.raises(BagError, match='nobag.*no metadata.yaml and no .mcap'):
        bag.read_info(tmp_path / 'nobag')
    with pytest.raises(BagError, match='no such'):
        list(bag.iter_frames(tmp_path / 'absent'))
    (tmp_path / 'nobag' / 'metadata.yaml').write_text('rosbag2_bagfile_information: [1, 2]\n')
    with pytest.raises(BagError, match='metadata.yaml.*malformed'):
        bag.read_info(tmp_path / 'nobag')


def _flip_chunk_byte(mcap_path, chunk_number=0):
    with open(mcap_path, 'rb') as stream:
        chunk = make_reader(stream).get_summary().chunk_indexes[chunk_number]
    data = bytearray(mcap_path.read_bytes())
    data[chunk.chunk_start_offset + chunk.chunk_length // 2] ^= 0xFF
    mcap_path.write_bytes(bytes(data))


def test_corrupted_chunk_is_an_error(tmp_path, frames):
    bag_dir = _write(tmp_path / 'corrupt', frames, chunk_size=2048)
    _flip_chunk_byte(bag_dir / 'corrupt_0.mcap', 1)
    for allow in (False, True):
        with pytest.raises(BagError, match=r'corrupt_0\.mcap.*corrupt'):
            list(bag.iter_frames(bag_dir, allow_truncated=allow))


def test_corruption_before_the_cut_of_a_truncated_file_is_not_truncation(tmp_path, frames):
    bag_dir = _write(tmp_path / 'both', frames, chunk_size=2048)
    _flip_chunk_byte(bag_dir / 'both_0.mcap', 0)
    _truncate(bag_dir)
    with pytest.raises(BagError, match=r'both_0\.mcap.*corrupt'):
        list(bag.iter_frames(bag_dir, allow_truncated=True))


def test_token_contract_violation_in_bag_names_file_topic_and_stamp(tmp_path):
    path = tmp_path / 'bad'
    image = tokens.array_to_image_dict(np.ones((1, D), np.float32), T0)
    image['encoding'] = 'rgb8'
    with BagWriter(path) as writer:
        writer.write_message(PLAN_TOKEN_TOPIC, IMAGE_TYPE, image, T0)
        writer.write_message('/riskmonitor/risk', 'std_msgs/msg/Float32', {'data': 0.5}, T0)
    with pytest.raises(BagError, match=rf'bad_0\.mcap.*{PLAN_TOKEN_TOPIC}.*{T0}.*rgb8'):
        list(bag.iter_frames(path, topics=[PLAN_TOKEN_TOPIC]))
    with pytest.raises(BagError, match=r'bad_0\.mcap.*/riskmonitor/risk is std_msgs'):
        list(bag.iter_frames(path, topics=['/riskmonitor/risk']))
    with BagWriter(tmp_path / 'nan') as writer:
        with pytest.raises(tokens.TokenContractError, match=f'{PLAN_TOKEN_TOPIC}.*{T0}'):
            writer.write_array(PLAN_TOKEN_TOPIC, [1.0, np.nan], T0)


def test_other_message_types_round_trip(tmp_path, frames):
    path = tmp_path / 'outputs'
    status = {'header': {'stamp': {'sec': 5, 'nanosec': 6}, 'frame_id': 'ego'}, 'status': [
        {'level': 1, 'name': 'riskmonitor', 'message': 'high risk', 'hardware_id': '',
         'values': [{'key': 'risk', 'value': '0.91'}]}]}
    with BagWriter(path, custom_data={'run': '1'}) as writer:
        writer.write_frame(*frames[0])
        for i in range(4):
            writer.write_message('/riskmonitor/risk', 'std_msgs/msg/Float32',
                                 {'data': 0.25 * i}, T0 + i)
            writer.write_message('/riskmonitor/brake', 'std_msgs/msg/Bool', {'data': i % 2 == 1},
                                 T0 + i, publish_time_ns=T0 + i - 1)
        writer.write_message('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray', status, T0)
    got = list(bag.iter_messages(path, ['/riskmonitor/risk', '/riskmonitor/brake']))
    risk = [m.data for t, _, _, m in got if t == '/riskmonitor/risk']
    brake = [m.data for t, _, _, m in got if t == '/riskmonitor/brake']
    assert risk == [0.0, 0.25, 0.5, 0.75] and brake == [False, True, False, True]
    assert {(t, ty) for t, ty, _, _ in got} == {
        ('/riskmonitor/risk', 'std_msgs/msg/Float32'), ('/riskmonitor/brake', 'std_msgs/msg/Bool')}
    assert [log for _, _, log, _ in got] == sorted(log for _, _, log, _ in got)
    [(_, _, _, diag)] = bag.iter_messages(path, '/diagnostics')
    assert diag.status[0].values[0].value == '0.91' and diag.header.frame_id == 'ego'
    info = bag.read_info(path)
    assert info.topics['/riskmonitor/brake'] == 'std_msgs/msg/Bool'
    assert info.message_counts['/riskmonitor/risk'] == 4
    with pytest.raises(BagError, match='not a token|frames are'):
        list(bag.iter_frames(path, topics=[PLAN_TOKEN_TOPIC, '/riskmonitor/risk'],
                             require=[PLAN_TOKEN_TOPIC]))


def test_write_serialized_keeps_bytes_and_qos(tmp_path):
    path = tmp_path / 'recorded'
    encode = serialize_dynamic('std_msgs/msg/Float32', bag.load_schema('std_msgs/msg/Float32'))
    data = encode['std_msgs/msg/Float32']({'data': 1.5})
    qos = [dict(bag.DEFAULT_QOS[0], reliability='best_effort', depth=5)]
    with BagWriter(path) as writer:
        writer.write_serialized('/rec', 'std_msgs/msg/Float32', data, T0,
                                qos_yaml=bag.dump_qos(qos))
    [(_, _, _, msg)] = bag.iter_messages(path)
    assert msg.data == 1.5
    meta = yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['topics_with_message_count'][0]['topic_metadata']['offered_qos_profiles'] == qos


def test_writer_guards(tmp_path, frames):
    path = _write(tmp_path / 'once', frames[:2])
    with pytest.raises(BagError, match='already exists'):
        BagWriter(path)
    _write(path, frames[2:4], overwrite=True)
    assert [f.stamp_ns for f in bag.iter_frames(path)] == [s for s, _ in frames[2:4]]
    (tmp_path / 'notes').mkdir()
    (tmp_path / 'notes' / 'keep.txt').write_text('precious')
    with pytest.raises(BagError, match='refusing to overwrite'):
        BagWriter(tmp_path / 'notes', overwrite=True)
    assert (tmp_path / 'notes' / 'keep.txt').exists()
    writer = BagWriter(tmp_path / 'typed')
    writer.write_array(PLAN_TOKEN_TOPIC, frames[0][1][PLAN_TOKEN_TOPIC], T0)
    with pytest.raises(BagError, match='is sensor_msgs/msg/Image'):
        writer.write_message(PLAN_TOKEN_TOPIC, 'std_msgs/msg/Float32', {'data': 1.0}, T0)
    with pytest.raises(BagError, match='no schema'):
        writer.write_message('/x', 'std_msgs/msg/String', {'data': 'a'}, T0)
    writer.close()
    writer.close()
    with pytest.raises(BagError, match='closed'):
        writer.write_array(PLAN_TOKEN_TOPIC, frames[0][1][PLAN_TOKEN_TOPIC], T0)
    assert bag.read_info(tmp_path / 'typed').message_counts == {PLAN_TOKEN_TOPIC: 1}


def _tiny_bag(path):
    with BagWriter(path) as writer:
        writer.write_frame(1, {PLAN_TOKEN_TOPIC: np.zeros((1, 4), np.float32)})
    return path


def test_find_bags_takes_a_bag_a_tree_or_a_glob(tmp_path):
    a = _tiny_bag(tmp_path / 'fleet' / 'day1' / 'drive_a')
    b = _tiny_bag(tmp_path / 'fleet' / 'day2' / 'drive_b')
    c = _tiny_bag(tmp_path / 'fleet' / 'drive_c')
    loose = tmp_path / 'fleet' / 'day2' / 'loose' / 'x.mcap'  # a folder of MCAP files: a bag
    loose.parent.mkdir()
    loose.write_bytes((b / 'drive_b_0.mcap').read_bytes())
    (tmp_path / 'fleet' / 'empty').mkdir()
    assert bag.find_bags(a) == [a]
    assert bag.find_bags(a / 'drive_a_0.mcap') == [a / 'drive_a_0.mcap']
    assert bag.find_bags(tmp_path / 'fleet') == [a, b, loose.parent, c]  # in path order
    assert bag.find_bags(f'{tmp_path}/fleet/day*/drive_*') == [a, b]
    assert bag.find_bags(f'{tmp_path}/fleet/**/drive_[ab]_0.mcap') == [
        a / 'drive_a_0.mcap', b / 'drive_b_0.mcap']
    assert bag.find_bags(f'{tmp_path}/fleet/*') == [a, b, loose.parent, c]  # once each
    with pytest.raises(BagError, match='empty: no bag under it'):
        bag.find_bags(tmp_path / 'fleet' / 'empty')
    with pytest.raises(BagError, match='matches no file'):
        bag.find_bags(f'{tmp_path}/fleet/day9*')
    with pytest.raises(BagError, match='matches no bag'):
        bag.find_bags(f'{tmp_path}/fleet/emp*')
    with pytest.raises(BagError, match='no such bag'):
        bag.find_bags(tmp_path / 'nowhere')
