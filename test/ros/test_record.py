"""`riskmonitor record` in its own process over real Fast DDS: --all, --compression, --duration,
--custom, and what `train` and `score` make of a recording whose recorder was killed.
"""
import csv
import json
import signal
import subprocess
import sys
import time

from cli_session import PERIOD_NS, T0, TOKEN_TOPICS
from mcap.reader import make_reader
from mcap.records import Chunk
from mcap.stream_reader import StreamReader
import numpy as np
import pytest
from rclpy.duration import Duration
from rclpy.qos import QoSProfile
from ros_harness import D, N_MODES, next_domain_id, riskmonitor_checkpoint, ros_env
from sensor_msgs.msg import Image
from std_msgs.msg import Float32, String
import yaml

from riskmonitor_ros import bag, synthetic, tokens
from riskmonitor_ros.checkpoint import read_checkpoint_info


def _image(rows, stamp_ns):
    return tokens.array_to_image(np.ones((rows, D), np.float32), stamp_ns)


def _subscribed(session, *pubs, timeout_s=30):
    """Spin until the recorder has subscribed to every publisher's topic."""
    return session.client.spin_until(
        lambda: all(p.get_subscription_count() > 0 for p in pubs), timeout_s)


def _acked(*pubs):
    return all(p.wait_for_all_acked(Duration(seconds=5)) for p in pubs)


def _stop(session, recorder):
    recorder.send_signal(signal.SIGINT)
    code, out, err = session.finish(recorder)
    assert code == 0, err
    return out, err


def test_record_all_takes_every_topic_that_has_a_schema_and_names_the_rest(session, tmp_path):
    node = session.client.node
    camera = node.create_publisher(Image, '/some/camera', 10)
    risk = node.create_publisher(Float32, '/other/risk', 10)
    chatter = node.create_publisher(String, '/chatter', 10)  # no schema in msg_schemas/
    out = tmp_path / 'all'
    recorder = session.cli('record', '--out', str(out), '--all')
    assert _subscribed(session, camera, risk)
    for i in range(5):
        camera.publish(_image(1, T0 + i * PERIOD_NS))
        risk.publish(Float32(data=0.25 * i))
        chatter.publish(String(data='not recorded'))
    assert _acked(camera, risk)
    _, err = _stop(session, recorder)
    info = bag.read_info(out)
    assert info.topics == {'/some/camera': bag.IMAGE_TYPE, '/other/risk': 'std_msgs/msg/Float32'}
    assert info.message_counts == {'/some/camera': 5, '/other/risk': 5}
    risks = [msg.data for _, _, _, msg in bag.iter_messages(out, ['/other/risk'])]
    assert risks == [0.0, 0.25, 0.5, 0.75, 1.0]
    warned = {line.split()[1] for line in err.splitlines() if 'not recorded' in line}
    assert {'/chatter', '/rosout'} <= warned  # std_msgs/String, rcl_interfaces/Log: no schema
    assert chatter.get_subscription_count() == 0


@pytest.mark.parametrize('compression', sorted(bag.COMPRESSIONS))
def test_compression_is_the_chunk_compression_of_the_file(session, tmp_path, compression):
    pub = session.client.node.create_publisher(Image, bag.PLAN_TOKEN_TOPIC, 10)
    out = tmp_path / compression
    recorder = session.cli('record', bag.PLAN_TOKEN_TOPIC, '--out', str(out), '--compression',
                           compression, '--chunk-size', '4096')
    assert _subscribed(session, pub)
    for i in range(20):
        pub.publish(_image(32, T0 + i * PERIOD_NS))  # 2 KB each: several chunks
    assert _acked(pub)
    _stop(session, recorder)
    (mcap_path,) = out.glob('*.mcap')
    with open(mcap_path, 'rb') as f:
        chunks = [r for r in StreamReader(f, emit_chunks=True).records if isinstance(r, Chunk)]
    with open(mcap_path, 'rb') as f:
        reader = make_reader(f)
        indexed = {c.compression for c in reader.get_summary().chunk_indexes}
        stamps = [tokens.stamp_to_ns(msg.header.stamp) for msg in
                  (_decode(m.data) for _, _, m in reader.iter_messages())]
    written = {'none': ''}.get(compression, compression)  # MCAP names no compression ''
    assert len(chunks) > 1 and {c.compression for c in chunks} == indexed == {written}
    assert stamps == [T0 + i * PERIOD_NS for i in range(20)]  # and it reads back


def _decode(data):
    from rclpy.serialization import deserialize_message
    return deserialize_message(data, Image)


def test_duration_stops_the_recorder_and_custom_data_lands_in_the_bag(session, tmp_path):
    pub = session.client.node.create_publisher(Image, bag.PLAN_TOKEN_TOPIC, 10)
    out = tmp_path / 'timed'
    duration_s = 5.0  # discovery alone took 3 s on a loaded 2-core machine
    started = time.monotonic()
    recorder = session.cli('record', bag.PLAN_TOKEN_TOPIC, '--out', str(out), '--duration',
                           str(duration_s), '--planner', 'uniad', '--custom', 'site=track 7',
                           'note=a=b')
    assert _subscribed(session, pub)
    subscribed = time.monotonic()
    sent = []

    def publish_until_it_exits():  # a planner that goes on publishing, about 50 Hz
        pub.publish(_image(1, T0 + len(sent) * PERIOD_NS))
        sent.append(time.monotonic())
        return recorder.poll() is not None
    assert session.client.spin_until(publish_until_it_exits, duration_s + 30)
    ended = time.monotonic()
    code, stdout, err = session.finish(recorder)
    assert code == 0, err
    # It stopped by itself: after the duration counted from its start-up, and soon after.
    assert ended - started >= duration_s
    assert ended - subscribed < duration_s + 3.0
    info = bag.read_info(out)
    assert (info.end_ns - info.start_ns) * 1e-9 <= duration_s
    assert 0 < info.message_counts[bag.PLAN_TOKEN_TOPIC] < len(sent)
    custom = {'site': 'track 7', 'note': 'a=b', 'riskmonitor.planner': 'uniad'}
    metadata = yaml.safe_load((out / 'metadata.yaml').read_text())
    assert metadata['rosbag2_bagfile_information']['custom_data'] == custom
    assert info.custom_data == custom


def _mcap_bytes(directory):
    return sum(p.stat().st_size for p in directory.glob('*.mcap'))


def _run(*argv):
    """Run `riskmonitor VERB ...` to completion; return (exit code, stdout, stderr lines)."""
    result = subprocess.run([sys.executable, '-m', 'riskmonitor_ros.cli.main', *argv, '--quiet'],
                            env=ros_env(next_domain_id()), capture_output=True, text=True,
                            timeout=600)
    return result.returncode, result.stdout, result.stderr.strip().splitlines()


def _warned_cut(err_lines, frames):
    """Return whether one warning line says the bag is truncated and `frames` frames were used."""
    return [line for line in err_lines if line.startswith('warning: ') and 'truncated' in line
            and f'used the {frames} frames before the cut' in line] != []


def _refused(*argv):
    code, _, err = _run(*argv)
    assert code == 1 and len(err) == 1, err  # one line, no traceback
    return err[0]


def test_score_and_train_of_a_killed_recording_need_allow_truncated(session, tmp_path):
    pubs = {t: session.client.node.create_publisher(Image, t, QoSProfile(depth=100))
            for t in TOKEN_TOPICS}
    out = tmp_path / 'killed'
    recorder = session.cli('record', '--out', str(out), '--n-modes', str(N_MODES),
                           '--chunk-size', '4096')
    assert _subscribed(session, *pubs.values())
    frames = list(synthetic.generate_frames(synthetic.SyntheticSpec(
        d=D, n_modes=N_MODES, sequences=40, frames_per_sequence=10)))
    sent = []

    def publish_a_frame():
        stamp, tensors = frames[len(sent)]
        for topic, array in tensors.items():
            pubs[topic].publish(tokens.array_to_image(array, stamp))
        sent.append(stamp)
        return len(sent) >= 150 and _mcap_bytes(out) > 32 * 1024
    assert session.client.spin_until(publish_a_frame, 60)
    recorder.send_signal(signal.SIGKILL)  # while frames are being published
    for _ in range(10):
        publish_a_frame()
    code, _, _ = session.finish(recorder)
    assert code == -signal.SIGKILL and len(sent) < len(frames)
    assert not (out / 'metadata.yaml').exists()
    cut = [f.stamp_ns for f in bag.iter_frames(out, allow_truncated=True)]
    assert 20 < len(cut) < len(sent) and cut == sent[:len(cut)]  # the frames before the cut
    checkpoint = riskmonitor_checkpoint(tmp_path / 'rm.safetensors')

    line = _refused('score', str(checkpoint), str(out), '--out', str(tmp_path / 'refused'))
    assert line.startswith('riskmonitor score: error: ') and 'killed_0.mcap' in line
    assert 'truncated' in line and '--allow-truncated' in line
    code, _, err = _run('score', str(checkpoint), str(out), '--out', str(tmp_path / 'scores'),
                        '--allow-truncated', '--no-plots')
    assert code == 0, err
    assert _warned_cut(err, len(cut))
    summary = json.loads((tmp_path / 'scores' / 'summary.json').read_text())
    assert summary['all']['frames'] == len(cut)
    with open(tmp_path / 'scores' / 'frames.csv') as f:
        assert [int(row['stamp_ns']) for row in csv.DictReader(f)] == cut

    trained = tmp_path / 'trained.safetensors'
    line = _refused('train', str(out), '--out', str(trained))
    assert line.startswith('riskmonitor train: error: ') and '--allow-truncated' in line
    assert not trained.exists()
    code, _, err = _run('train', str(out), '--out', str(trained), '--allow-truncated',
                        '--epochs', '2', '--ensemble', '2')
    assert code == 0, err
    assert _warned_cut(err, len(cut))
    data = read_checkpoint_info(trained).info['data']
    assert data['train_frames'] + data['val_frames'] == len(cut)
