import pytest

from riskmonitor_ros.pairing import FramePairer, MOTION, PLAN

S = 1_000_000_000


def test_pairs_by_exact_stamp_in_either_order():
    p = FramePairer()
    assert p.add(PLAN, 5 * S, 'p5', 0.0) is None
    assert p.add(MOTION, 5 * S, 'm5', 0.0) == (5 * S, 'p5', 'm5')
    assert p.add(MOTION, 6 * S, 'm6', 0.0) is None
    assert p.add(PLAN, 6 * S, 'p6', 0.0) == (6 * S, 'p6', 'm6')
    assert p.pending == 0


def test_a_frame_is_returned_once_and_duplicates_are_counted():
    p = FramePairer()
    p.add(PLAN, S, 'p', 0.0)
    assert p.add(MOTION, S, 'm', 0.0) is not None
    assert p.add(MOTION, S, 'm again', 0.0) is None
    assert p.add(PLAN, S, 'p again', 0.0) is None
    assert p.counters.duplicates == 2 and p.pending == 0


def test_unmatched_halves_expire_after_the_bounded_time():
    p = FramePairer(expiry_s=1.0)
    p.add(PLAN, S, 'p1', 0.0)
    p.expire(0.9)
    assert p.pending == 1
    p.expire(1.1)
    assert p.pending == 0 and p.counters.expired == 1
    assert p.add(MOTION, S, 'm1', 1.2) is None  # too late: waits alone now


def test_older_halves_are_dropped_when_a_newer_frame_completes():
    p = FramePairer()
    p.add(PLAN, 1 * S, 'p1', 0.0)           # its motion tokens never come
    p.add(PLAN, 2 * S, 'p2', 0.0)
    assert p.add(MOTION, 2 * S, 'm2', 0.0) == (2 * S, 'p2', 'm2')
    assert p.counters.expired == 1 and p.pending == 0
    assert p.add(MOTION, 1 * S, 'm1', 0.0) is None  # out of order: never after a newer frame
    assert p.counters.late == 1


def test_slop_pairs_near_stamps_and_names_the_frame_by_the_plan_token():
    p = FramePairer(slop_ns=10_000_000)
    p.add(MOTION, S + 4_000_000, 'm', 0.0)
    p.add(MOTION, S + 30_000_000, 'far', 0.0)
    assert p.add(PLAN, S, 'p', 0.0) == (S, 'p', 'm')


def test_backward_jump_resets_instead_of_stalling():
    p = FramePairer(backward_jump_ns=S)
    for t in (100, 101):
        p.add(PLAN, t * S, 'p', 0.0)
        p.add(MOTION, t * S, 'm', 0.0)
    p.add(PLAN, 102 * S, 'pending', 0.0)
    assert p.add(PLAN, 3 * S, 'p3', 0.0) is None  # a bag loop
    assert p.counters.resets == 1 and p.pending == 1
    assert p.add(MOTION, 3 * S, 'm3', 0.0) == (3 * S, 'p3', 'm3')


def test_pending_memory_is_bounded():
    p = FramePairer(max_pending=4)
    for t in range(10):
        p.add(PLAN, t * S, 'p', 0.0)
    assert p.pending == 4 and p.counters.expired == 6


def test_invalid_arguments():
    with pytest.raises(ValueError):
        FramePairer(slop_ns=-1)
    with pytest.raises(ValueError, match='kind'):
        FramePairer().add('waypoints', 0, None, 0.0)
