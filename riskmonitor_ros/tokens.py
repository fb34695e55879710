"""Token contract: planner tensors as stamped single-channel float images (sensor_msgs/msg/Image).

Every tensor travels as an Image with encoding '32FC1', is_bigendian 0, height = rows,
width = cols, step = width * 4 and row-major little-endian float32 data; header.stamp is the
planner frame's time. Plan token: 1 x d. Motion tokens: (N_a * N_m) x d, agent-major (rows
a * N_m .. a * N_m + N_m - 1 are agent a's modes), N_a may be 0. Collision loss: 1 x 1.

No rclpy or message package is imported at module level: images from rclpy (data is an
array.array('B')) and decoded MCAP messages (data is bytes or a list) are read the same way.
"""
import array as pyarray

import numpy as np

ENCODING = '32FC1'
MAX_TENSOR_BYTES = 64 * 1024 * 1024
NS_PER_S = 1_000_000_000
_INT32_MAX = 2**31 - 1
_DTYPE = np.dtype('<f4')
_BYTE_BUFFERS = (bytes, bytearray, memoryview, pyarray.array)


# Reasons a message is refused, as counted by the node: one word each.
REASONS = ('not_image', 'encoding', 'endianness', 'width', 'step', 'data_size', 'too_large',
           'non_finite', 'shape', 'range', 'missing_geometry')


class TokenContractError(ValueError):
    """A tensor or Image message violates the token contract; `reason` is one of REASONS."""

    def __init__(self, what, topic='', stamp_ns=None, reason='shape'):
        self.what = what
        self.reason = reason
        self.topic = topic
        self.stamp_ns = stamp_ns
        where = f' on topic {topic!r}' if topic else ''
        if stamp_ns is not None:
            where += f' at stamp {_format_stamp(stamp_ns)}'
        super().__init__(f'token contract violated{where}: {what}')


def _format_stamp(stamp_ns):
    sec, nanosec = divmod(int(stamp_ns), NS_PER_S)
    return f'{sec}.{nanosec:09d} ({stamp_ns} ns)'


def stamp_to_ns(stamp) -> int:
    """Return the nanoseconds of a stamp with .sec and .nanosec (ROS message or decoded)."""
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def ns_to_stamp(stamp_ns: int) -> tuple[int, int]:
    """Return (sec, nanosec) of a non-negative nanosecond time."""
    stamp_ns = int(stamp_ns)
    if stamp_ns < 0:
        raise ValueError(f'stamp {stamp_ns} ns is negative')
    sec, nanosec = divmod(stamp_ns, NS_PER_S)
    if sec > _INT32_MAX:
        raise ValueError(f'stamp {stamp_ns} ns does not fit builtin_interfaces/Time (int32 sec)')
    return sec, nanosec


def _as_matrix(array, stamp_ns):
    """Return array as a C-contiguous little-endian float32 (rows, cols) matrix."""
    try:
        # Overflow to +-inf is refused below, by the finiteness check.
        with np.errstate(over='ignore'):
            matrix = np.ascontiguousarray(np.asarray(array), dtype=_DTYPE)
    except (TypeError, ValueError) as exc:
        raise TokenContractError(f'not a numeric array ({exc})', stamp_ns=stamp_ns,
                                 reason='not_image') from exc
    if matrix.ndim == 0:
        matrix = matrix.reshape(1, 1)
    elif matrix.ndim == 1:
        matrix = matrix.reshape(1, -1)
    elif matrix.ndim == 3:
        # (N_a, N_m, d) motion tokens -> (N_a * N_m, d), agent-major.
        matrix = matrix.reshape(matrix.shape[0] * matrix.shape[1], matrix.shape[2])
    elif matrix.ndim != 2:
        raise TokenContractError(f'{matrix.ndim}-D array {matrix.shape}; expected 1-D, 2-D or '
                                 '3-D (N_a, N_m, d)', stamp_ns=stamp_ns)
    if matrix.nbytes > MAX_TENSOR_BYTES:
        raise TokenContractError(f'{matrix.shape} float32 is {matrix.nbytes} bytes, over the '
                                 f'{MAX_TENSOR_BYTES} byte limit', stamp_ns=stamp_ns,
                                 reason='too_large')
    _check_finite(matrix, '', stamp_ns)
    return matrix


def _check_finite(matrix, topic, stamp_ns):
    finite = np.isfinite(matrix)
    if not finite.all():
        row, col = np.argwhere(~finite)[0]
        raise TokenContractError(
            f'{matrix.size - int(finite.sum())} non-finite value(s), first {matrix[row, col]} '
            f'at row {row}, col {col}', topic, stamp_ns, reason='non_finite')


def array_to_image_dict(array, stamp_ns: int, frame_id: str = '') -> dict:
    """Return a tensor as a plain dict in the sensor_msgs/msg/Image field layout."""
    sec, nanosec = ns_to_stamp(stamp_ns)
    matrix = _as_matrix(array, stamp_ns)
    height, width = matrix.shape
    return {
        'header': {'stamp': {'sec': sec, 'nanosec': nanosec}, 'frame_id': str(frame_id)},
        'height': height,
        'width': width,
        'encoding': ENCODING,
        'is_bigendian': 0,
        'step': width * _DTYPE.itemsize,
        'data': matrix.tobytes(),
    }


def array_to_image(array, stamp_ns: int, frame_id: str = ''):
    """Return a tensor as a sensor_msgs.msg.Image (imports sensor_msgs lazily)."""
    from sensor_msgs.msg import Image

    sec, nanosec = ns_to_stamp(stamp_ns)
    matrix = _as_matrix(array, stamp_ns)
    msg = Image()
    msg.header.stamp.sec = sec
    msg.header.stamp.nanosec = nanosec
    msg.header.frame_id = str(frame_id)
    msg.height, msg.width = matrix.shape
    msg.encoding = ENCODING
    msg.is_bigendian = 0
    msg.step = matrix.shape[1] * _DTYPE.itemsize
    # One copy, the matrix's buffer into the message's array (frombytes, ~20 us for 300 x 256);
    # the setter then only checks the typecode, where bytes or a list would be iterated element
    # by element.
    data = pyarray.array('B')
    if matrix.size:  # (a view of zero rows, N_a = 0, cannot be cast)
        data.frombytes(memoryview(matrix).cast('B'))
    msg.data = data
    return msg


def _stamp_of(msg):
    header = getattr(msg, 'header', None)
    stamp = getattr(header, 'stamp', None)
    if stamp is None:
        return None
    try:
        return stamp_to_ns(stamp)
    except (AttributeError, TypeError, ValueError):
        return None


def image_to_array(msg, topic: str = '', width: int | None = None) -> np.ndarray:
    """Return the (height, width) float32 tensor of a contract Image, validated."""
    stamp_ns = _stamp_of(msg)

    def fail(what, reason):
        raise TokenContractError(what, topic, stamp_ns, reason)

    try:
        encoding, bigendian, data = msg.encoding, int(msg.is_bigendian), msg.data
        height, cols, step = int(msg.height), int(msg.width), int(msg.step)
    except (AttributeError, TypeError, ValueError) as exc:
        fail(f'not a sensor_msgs/msg/Image ({exc})', 'not_image')
    if encoding != ENCODING:
        fail(f'encoding is {encoding!r}, expected {ENCODING!r}', 'encoding')
    if bigendian != 0:
        fail(f'is_bigendian is {bigendian}, expected 0 (little-endian)', 'endianness')
    if width is not None and cols != width:
        fail(f'width is {cols}, expected {width}', 'width')
    if step != cols * _DTYPE.itemsize:
        fail(f'step is {step}, expected width * 4 = {cols * _DTYPE.itemsize}', 'step')
    nbytes = height * step
    if nbytes > MAX_TENSOR_BYTES:
        fail(f'{height} x {cols} float32 is {nbytes} bytes, over the {MAX_TENSOR_BYTES} byte '
             'limit', 'too_large')
    if isinstance(data, _BYTE_BUFFERS):
        buffer = memoryview(data).cast('B')
        size = buffer.nbytes
    else:
        size = len(data)
    if size != nbytes:
        fail(f'data has {size} bytes, expected height * step = {height} * {step} = {nbytes}',
             'data_size')
    if not isinstance(data, _BYTE_BUFFERS):
        try:
            buffer = np.asarray(data, dtype=np.uint8)
        except (OverflowError, TypeError, ValueError) as exc:
            fail(f'data is not a byte sequence ({exc})', 'data_size')
    # Zero-copy view: shares memory with msg.data (read-only when data is bytes).
    matrix = np.frombuffer(buffer, dtype=_DTYPE).reshape(height, cols)
    _check_finite(matrix, topic, stamp_ns)
    return matrix


def check_plan_token(matrix, d: int, topic='', stamp_ns=None) -> np.ndarray:
    """Return the (d,) plan token of a validated (1, d) tensor."""
    if matrix.shape != (1, d):
        raise TokenContractError(f'plan token is {matrix.shape[0]} x {matrix.shape[1]}, '
                                 f'expected 1 x {d}', topic, stamp_ns)
    return matrix[0]


def check_motion_tokens(matrix, d: int, n_modes: int, topic='', stamp_ns=None) -> np.ndarray:
    """Return the (N_a, N_m, d) motion tokens of a validated (N_a * N_m, d) tensor."""
    if n_modes < 1:
        raise ValueError(f'n_modes must be positive, got {n_modes}')
    if matrix.ndim != 2 or matrix.shape[1] != d:
        raise TokenContractError(f'motion tokens are {" x ".join(map(str, matrix.shape))}, '
                                 f'expected (N_a * {n_modes}) x {d}', topic, stamp_ns)
    if matrix.shape[0] % n_modes:
        raise TokenContractError(f'motion tokens have {matrix.shape[0]} rows, not a multiple of '
                                 f'n_modes = {n_modes}', topic, stamp_ns)
    return matrix.reshape(matrix.shape[0] // n_modes, n_modes, d)


def check_collision_loss(matrix, topic='', stamp_ns=None) -> float:
    """Return the collision loss of a validated (1, 1) tensor."""
    if matrix.shape != (1, 1):
        raise TokenContractError(f'collision loss is {matrix.shape[0]} x {matrix.shape[1]}, '
                                 'expected 1 x 1', topic, stamp_ns)
    return float(matrix[0, 0])


def plan_token_from_image(msg, d: int, topic='') -> np.ndarray:
    """Return the (d,) plan token of a 1 x d Image."""
    return check_plan_token(image_to_array(msg, topic, width=d), d, topic, _stamp_of(msg))


def motion_tokens_from_image(msg, d: int, n_modes: int, topic='') -> np.ndarray:
    """Return the (N_a, N_m, d) motion tokens of an (N_a * N_m) x d Image."""
    if n_modes < 1:
        raise ValueError(f'n_modes must be positive, got {n_modes}')
    return check_motion_tokens(image_to_array(msg, topic, width=d), d, n_modes, topic,
                               _stamp_of(msg))


def collision_loss_from_image(msg, topic='') -> float:
    """Return the collision loss of a 1 x 1 Image."""
    return check_collision_loss(image_to_array(msg, topic, width=1), topic, _stamp_of(msg))
