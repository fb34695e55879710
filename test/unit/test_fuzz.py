"""Property-based fuzzing (hypothesis) of the token contract and of bag reading.

Every generated input is either accepted, giving a well-formed finite tensor, or refused with
one line of the module's own error (TokenContractError naming the topic and the stamp;
BagError naming the file): never another exception, never a hang (each case has a deadline).
CI runs RISKMONITOR_FUZZ_EXAMPLES (default 200) cases a property; benchmarks/bench_fuzz.py
runs 10,000 and more.
"""
from collections import Counter
import os
from types import SimpleNamespace

from hypothesis import given, HealthCheck, settings, strategies as st
from hypothesis.extra import numpy as hnp
import numpy as np

from riskmonitor_ros import bag, synthetic, tokens

EXAMPLES = int(os.environ.get('RISKMONITOR_FUZZ_EXAMPLES', '200'))
FUZZ = settings(max_examples=EXAMPLES, deadline=10_000, derandomize=EXAMPLES <= 1000,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                       HealthCheck.function_scoped_fixture])
D, N_MODES, TOPIC = 8, 3, '/planner/motion_tokens'
FLOATS = hnp.from_dtype(np.dtype('<f4'), allow_nan=True, allow_infinity=True)
OUTCOMES = Counter()  # (property, outcome) -> cases, for benchmarks/bench_fuzz.py


def _image(stamp_ns, height, width, step, encoding, bigendian, data):
    sec, nanosec = divmod(stamp_ns, 10**9)
    return SimpleNamespace(header=SimpleNamespace(stamp=SimpleNamespace(sec=sec, nanosec=nanosec)),
                           height=height, width=width, step=step, encoding=encoding,
                           is_bigendian=bigendian, data=data)


def _check(name, parse, msg, stamp_ns, shape_ok):
    try:
        array = parse(msg)
    except tokens.TokenContractError as err:
        text = str(err)
        assert '\n' not in text and TOPIC in text and str(stamp_ns) in text, text
        assert err.reason in tokens.REASONS
        OUTCOMES[name, f'refused: {err.reason}'] += 1
        return
    assert shape_ok(array.shape) and array.dtype == np.float32 and np.isfinite(array).all()
    OUTCOMES[name, 'accepted'] += 1


@st.composite
def images(draw):
    """Image messages near the contract: a float32 matrix, then some fields broken."""
    stamp = draw(st.integers(0, 2**62))
    rows = draw(st.sampled_from([1, 1, 2, 3, 6, 0, 12]))  # a plan row, agents' modes
    cols = draw(st.sampled_from([D, D, D, D - 1, D + 1, 0]))
    matrix = draw(hnp.arrays(np.dtype('<f4'), (rows, cols), elements=FLOATS))
    data = matrix.tobytes()
    height, width, step = rows, cols, cols * 4
    encoding, bigendian = '32FC1', 0
    for field in draw(st.sets(st.sampled_from(
            ['height', 'width', 'step', 'encoding', 'bigendian', 'cut', 'grow']))):
        if field == 'height':
            height = draw(st.integers(0, 2**31))
        elif field == 'width':
            width = draw(st.integers(0, 2**31))
        elif field == 'step':
            step = draw(st.integers(0, 2**31))
        elif field == 'encoding':
            encoding = draw(st.sampled_from(['32FC2', '64FC1', 'mono8', '', '32fc1', '8UC4']))
        elif field == 'bigendian':
            bigendian = 1
        elif field == 'cut':
            data = data[:draw(st.integers(0, len(data)))]
        else:
            data += draw(st.binary(min_size=1, max_size=64))
    return stamp, _image(stamp, height, width, step, encoding, bigendian, data)


@FUZZ
@given(images())
def test_motion_tokens_are_accepted_well_formed_or_refused_in_one_line(case):
    stamp, msg = case
    _check('motion tokens', lambda m: tokens.motion_tokens_from_image(m, D, N_MODES, TOPIC),
           msg, stamp,
           lambda shape: len(shape) == 3 and shape[1:] == (N_MODES, D))


@FUZZ
@given(images())
def test_plan_tokens_are_accepted_well_formed_or_refused_in_one_line(case):
    stamp, msg = case
    _check('plan token', lambda m: tokens.plan_token_from_image(m, D, TOPIC), msg, stamp,
           lambda shape: shape == (D,))


_BAG = {}


def _valid_bag_bytes(tmp_path_factory):
    if 'bytes' not in _BAG:
        path = tmp_path_factory.mktemp('fuzz') / 'drive'
        synthetic.write_bag(path, synthetic.SyntheticSpec(d=D, sequences=2,
                                                          frames_per_sequence=3))
        (mcap,) = bag.read_info(path).mcap_paths
        _BAG['bytes'] = mcap.read_bytes()
    return _BAG['bytes']


@st.composite
def damaged(draw, data):
    """A valid MCAP file with bytes flipped, cut or inserted."""
    data = bytearray(data)
    for _ in range(draw(st.integers(1, 4))):
        kind = draw(st.sampled_from(['flip', 'cut', 'insert', 'length']))
        at = draw(st.integers(0, max(len(data) - 1, 0)))
        if kind == 'flip' and data:
            data[at] ^= draw(st.integers(1, 255))
        elif kind == 'cut':
            data = data[:at]
        elif kind == 'insert':
            data[at:at] = draw(st.binary(min_size=1, max_size=32))
        elif len(data) >= at + 8:  # a plausible record length turned huge
            data[at:at + 8] = draw(st.integers(2**31, 2**64 - 1)).to_bytes(8, 'little')
    return bytes(data)


def test_damaged_bags_are_read_or_refused_in_one_line_naming_the_file(
        tmp_path, tmp_path_factory):
    valid = _valid_bag_bytes(tmp_path_factory)
    path = tmp_path / 'damaged.mcap'

    @FUZZ
    @given(damaged(valid), st.booleans())
    def check(data, allow_truncated):
        path.write_bytes(data)
        try:
            bag.read_info(path, allow_truncated)
            frames = list(bag.iter_frames(path, allow_truncated=allow_truncated))
        except bag.BagError as err:
            text = str(err)
            assert '\n' not in text and str(path) in text, text
            OUTCOMES['bag reading', 'refused'] += 1
            return
        for frame in frames:  # what is read is what the contract allows
            assert frame.tensors[bag.PLAN_TOKEN_TOPIC].shape == (1, D)
        OUTCOMES['bag reading', f'read ({"all" if len(frames) == 6 else "some"} frames)'] += 1
    check()
