"""Token contract: numpy <-> sensor_msgs/msg/Image round trips and every validation failure."""
import array
import types

import numpy as np
import pytest

from riskmonitor_ros import tokens
from riskmonitor_ros.tokens import TokenContractError

TOPIC = '/planner/motion_tokens'
STAMP_NS = 1_700_000_123_000_000_456
STAMP_TEXT = '1700000123.000000456'
D = 16
N_MODES = 6


def _rng():
    return np.random.default_rng(7)


def _decoded(image_dict):
    """Return an attribute-access object shaped like an mcap_ros2 decoded Image."""
    header = image_dict['header']
    ns = types.SimpleNamespace
    return ns(header=ns(stamp=ns(**header['stamp']), frame_id=header['frame_id']),
              **{k: v for k, v in image_dict.items() if k != 'header'})


@pytest.fixture(params=['rclpy', 'decoded'])
def to_msg(request):
    """Return a function making an Image of either flavour from an array and a stamp."""
    if request.param == 'rclpy':
        return tokens.array_to_image

    def decoded(array, stamp_ns, frame_id=''):
        return _decoded(tokens.array_to_image_dict(array, stamp_ns, frame_id))

    return decoded


def test_stamp_conversions():
    assert tokens.ns_to_stamp(STAMP_NS) == (1_700_000_123, 456)
    assert tokens.stamp_to_ns(types.SimpleNamespace(sec=1_700_000_123, nanosec=456)) == STAMP_NS
    assert tokens.ns_to_stamp(0) == (0, 0)
    with pytest.raises(ValueError):
        tokens.ns_to_stamp(-1)
    with pytest.raises(ValueError):
        tokens.ns_to_stamp(2**31 * tokens.NS_PER_S)


def test_plan_token_round_trip(to_msg):
    plan = _rng().standard_normal(D).astype(np.float32)
    msg = to_msg(plan, STAMP_NS, 'ego')
    assert (msg.height, msg.width, msg.step) == (1, D, 4 * D)
    assert (msg.encoding, msg.is_bigendian, msg.header.frame_id) == ('32FC1', 0, 'ego')
    assert tokens.stamp_to_ns(msg.header.stamp) == STAMP_NS
    out = tokens.plan_token_from_image(msg, D, '/planner/plan_token')
    assert out.shape == (D,) and out.dtype == np.float32
    np.testing.assert_array_equal(out, plan)


@pytest.mark.parametrize('n_agents', [0, 1, 5])
def test_motion_tokens_round_trip(to_msg, n_agents):
    motion = _rng().standard_normal((n_agents, N_MODES, D)).astype(np.float32)
    msg = to_msg(motion.reshape(n_agents * N_MODES, D), STAMP_NS)
    assert (msg.height, msg.width) == (n_agents * N_MODES, D)
    out = tokens.motion_tokens_from_image(msg, D, N_MODES, TOPIC)
    assert out.shape == (n_agents, N_MODES, D)
    np.testing.assert_array_equal(out, motion)
    rows = tokens.image_to_array(msg, TOPIC, width=D)
    for agent in range(n_agents):  # agent-major: rows a * N_m .. a * N_m + N_m - 1
        np.testing.assert_array_equal(rows[agent * N_MODES:(agent + 1) * N_MODES], motion[agent])


def test_motion_tokens_accept_3d_input(to_msg):
    motion = _rng().standard_normal((3, N_MODES, D))  # float64 on purpose
    msg = to_msg(motion, STAMP_NS)
    assert (msg.height, msg.width) == (3 * N_MODES, D)
    np.testing.assert_array_equal(tokens.motion_tokens_from_image(msg, D, N_MODES),
                                  motion.astype(np.float32))


def test_empty_motion_tokens_have_no_data(to_msg):
    msg = to_msg(np.zeros((0, N_MODES, D), np.float32), STAMP_NS)
    assert (msg.height, msg.width, len(msg.data)) == (0, D, 0)
    assert tokens.motion_tokens_from_image(msg, D, N_MODES).shape == (0, N_MODES, D)


def test_collision_loss_round_trip(to_msg):
    for value in (np.float32(0.25), 3.5, [[-1.0]]):
        msg = to_msg(value, STAMP_NS)
        assert (msg.height, msg.width) == (1, 1)
        assert tokens.collision_loss_from_image(msg, '/planner/collision_loss') == \
            float(np.float32(np.asarray(value).ravel()[0]))


def test_data_is_little_endian_float32_row_major():
    matrix = np.arange(6, dtype=np.float32).reshape(2, 3)
    image = tokens.array_to_image_dict(matrix, STAMP_NS)
    assert image['data'] == matrix.astype('<f4').tobytes(order='C')
    assert image['header'] == {'stamp': {'sec': 1_700_000_123, 'nanosec': 456}, 'frame_id': ''}
    big = matrix.astype('>f4')
    assert tokens.array_to_image_dict(big, STAMP_NS)['data'] == image['data']


def test_rclpy_image_is_a_real_message_and_read_zero_copy():
    from sensor_msgs.msg import Image

    matrix = _rng().standard_normal((30, D)).astype(np.float32)
    msg = tokens.array_to_image(matrix, STAMP_NS)
    assert isinstance(msg, Image)
    assert isinstance(msg.data, array.array) and msg.data.typecode == 'B'
    out = tokens.image_to_array(msg, TOPIC, width=D)
    assert np.shares_memory(out, np.frombuffer(msg.data, dtype=np.uint8))
    np.testing.assert_array_equal(out, matrix)


def test_decoded_bytes_and_list_data_read():
    matrix = _rng().standard_normal((4, D)).astype(np.float32)
    image = tokens.array_to_image_dict(matrix, STAMP_NS)
    from_bytes = tokens.image_to_array(_decoded(image))
    assert from_bytes.base is not None  # a view of the bytes, not a copy
    image['data'] = list(image['data'])
    np.testing.assert_array_equal(tokens.image_to_array(_decoded(image)), matrix)


def _bad(field=None, value=None, matrix=None):
    image = tokens.array_to_image_dict(np.ones((N_MODES, D), np.float32) if matrix is None
                                       else matrix, STAMP_NS)
    if field is not None:
        image[field] = value
    return _decoded(image)


def _nan_image(value):
    image = tokens.array_to_image_dict(np.ones((2, D), np.float32), STAMP_NS)
    data = np.frombuffer(image['data'], dtype='<f4').copy()
    data[D + 3] = value
    image['data'] = data.tobytes()
    return _decoded(image)


class _HugeData:
    def __len__(self):
        raise AssertionError('the size guard must reject before touching data')


@pytest.mark.parametrize('msg, call, reason, code', [
    (_bad('encoding', 'rgb8'), 'array', "encoding is 'rgb8'", 'encoding'),
    (_bad('encoding', '64FC1'), 'array', 'encoding', 'encoding'),
    (_bad('is_bigendian', 1), 'array', 'is_bigendian is 1', 'endianness'),
    (_bad('step', 4 * D + 4), 'array', 'step is', 'step'),
    (_bad('data', b'\0' * (N_MODES * 4 * D - 4)), 'array', 'data has', 'data_size'),
    (_bad('data', b'\0' * (N_MODES * 4 * D + 4)), 'array', 'data has', 'data_size'),
    (_bad('width', D - 1), 'array_width', 'width is 15, expected 16', 'width'),
    (_nan_image(np.nan), 'array', 'non-finite', 'non_finite'),
    (_nan_image(np.inf), 'array', 'non-finite', 'non_finite'),
    (_nan_image(-np.inf), 'array', 'row 1, col 3', 'non_finite'),
    (_bad('height', 2**30), 'array', 'byte limit', 'too_large'),
    (_bad('data', _HugeData(), matrix=np.ones((1, D), np.float32)), 'huge', 'byte limit',
     'too_large'),
    (_bad(matrix=np.ones((N_MODES + 1, D), np.float32)), 'motion', 'not a multiple of',
     'shape'),
    (_bad(matrix=np.ones((2, D), np.float32)), 'plan', 'expected 1', 'shape'),
    (_bad(matrix=np.ones((1, D), np.float32)), 'plan_width', 'width is 16, expected 8', 'width'),
    (_bad(matrix=np.ones((2, 1), np.float32)), 'loss', 'expected 1', 'shape'),
    (_bad(matrix=np.ones((1, 2), np.float32)), 'loss', 'width is 2, expected 1', 'width'),
    (types.SimpleNamespace(header=types.SimpleNamespace(
        stamp=types.SimpleNamespace(sec=1_700_000_123, nanosec=456))), 'array', 'not a sensor',
     'not_image'),
])
def test_every_violation_names_topic_and_stamp(msg, call, reason, code):
    if call == 'huge':
        msg.height = tokens.MAX_TENSOR_BYTES // (4 * D) + 1
    calls = {
        'array': lambda: tokens.image_to_array(msg, TOPIC),
        'array_width': lambda: tokens.image_to_array(msg, TOPIC, width=D),
        'huge': lambda: tokens.image_to_array(msg, TOPIC),
        'motion': lambda: tokens.motion_tokens_from_image(msg, D, N_MODES, TOPIC),
        'plan': lambda: tokens.plan_token_from_image(msg, D, TOPIC),
        'plan_width': lambda: tokens.plan_token_from_image(msg, 8, TOPIC),
        'loss': lambda: tokens.collision_loss_from_image(msg, TOPIC),
    }
    with pytest.raises(TokenContractError) as excinfo:
        calls[call]()
    text = str(excinfo.value)
    assert TOPIC in text and STAMP_TEXT in text and reason in text, text
    assert isinstance(excinfo.value, ValueError)
    assert excinfo.value.reason == code and code in tokens.REASONS


def test_rclpy_image_violation_names_topic_and_stamp():
    msg = tokens.array_to_image(np.ones((1, D), np.float32), STAMP_NS)
    msg.encoding = 'mono8'
    with pytest.raises(TokenContractError, match=f'{TOPIC}.*{STAMP_TEXT}.*mono8'):
        tokens.image_to_array(msg, TOPIC)


@pytest.mark.parametrize('bad, reason', [
    (np.full((2, 3), np.nan), 'non-finite'),
    (np.array([1.0, np.inf]), 'non-finite'),
    (np.array([1e39]), 'non-finite'),  # overflows float32
    (np.ones((1, 2, 3, 4)), '4-D'),
    (np.array(['a', 'b']), 'not a numeric array'),
])
def test_array_to_image_refuses(bad, reason):
    for convert in (tokens.array_to_image_dict, tokens.array_to_image):
        with pytest.raises(TokenContractError, match=reason) as excinfo:
            convert(bad, STAMP_NS)
        assert STAMP_TEXT in str(excinfo.value)


def test_array_to_image_refuses_absurd_size(monkeypatch):
    monkeypatch.setattr(tokens, 'MAX_TENSOR_BYTES', 1024)
    with pytest.raises(TokenContractError, match='byte limit'):
        tokens.array_to_image_dict(np.zeros((2, 129), np.float32), STAMP_NS)
    assert tokens.array_to_image_dict(np.zeros((2, 128), np.float32), STAMP_NS)['height'] == 2


def test_motion_tokens_need_positive_modes():
    with pytest.raises(ValueError):
        tokens.motion_tokens_from_image(_bad(), D, 0)
