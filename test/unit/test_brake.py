import pytest

from riskmonitor_ros.brake import brake_series, BrakePolicy, BrakeSettings


def test_engages_after_k_consecutive_frames_over_threshold():
    s = BrakeSettings(threshold=0.5, hysteresis=0.1, engage_frames=3, min_hold_s=0.0)
    risks = [0.6, 0.7, 0.2, 0.6, 0.6, 0.6, 0.6]
    assert brake_series(risks, range(7), s) == [False, False, False, False, False, True, True]


def test_threshold_is_inclusive_and_release_needs_the_lower_threshold():
    s = BrakeSettings(threshold=0.5, hysteresis=0.4, engage_frames=1, min_hold_s=0.0)
    risks = [0.5, 0.4, 0.31, 0.3, 0.29, 0.5]
    # Engaged at 0.5; 0.4, 0.31 and 0.3 are not under 0.5 * (1 - 0.4); 0.29 is.
    assert brake_series(risks, range(6), s) == [True, True, True, True, False, True]


def test_the_hysteresis_is_relative_to_a_low_threshold():
    s = BrakeSettings(threshold=0.05, hysteresis=0.2, engage_frames=1, min_hold_s=0.0)
    risks = [0.06, 0.041, 0.0405, 0.039, 0.05]
    # A calibrated risk on rare collisions: engaged at 0.06, released under 0.05 * 0.8 = 0.04.
    assert brake_series(risks, range(5), s) == [True, True, True, False, True]


def test_each_frame_may_bring_its_own_threshold():
    # A fused monitor's frames brake at the fusion's threshold, token-only ones at the tokens'
    # (the node's BrakePolicy.update(risk, t, threshold)); release is relative to the frame's.
    s = BrakeSettings(threshold=0.5, hysteresis=0.2, engage_frames=1, min_hold_s=0.0)
    risks = [0.45, 0.55, 0.7, 0.6, 0.55, 0.3]
    thresholds = [0.5, 0.6, 0.5, 0.8, 0.5, 0.5]
    assert brake_series(risks, range(6), s, thresholds) == [False, False, True, False, True,
                                                            False]
    assert brake_series(risks, range(6), s, [0.5] * 6) == brake_series(risks, range(6), s)


def test_minimum_hold_time_on_the_callers_clock():
    s = BrakeSettings(threshold=0.5, hysteresis=0.0, engage_frames=1, min_hold_s=1.0)
    policy = BrakePolicy(s)
    assert policy.update(0.9, 10.0) is True
    assert policy.update(0.0, 10.5) is True    # held: only 0.5 s
    assert policy.update(0.0, 10.99) is True
    assert policy.update(0.0, 11.0) is False   # 1.0 s since engaging
    assert policy.update(0.9, 11.1) is True


def test_reset_forgets_the_history():
    policy = BrakePolicy(BrakeSettings(0.5, 0.1, engage_frames=2, min_hold_s=5.0))
    policy.update(0.9, 0.0)
    policy.update(0.9, 0.1)
    assert policy.braking
    policy.reset()
    assert not policy.braking and policy.update(0.9, 0.2) is False


@pytest.mark.parametrize('kwargs, match', [
    (dict(threshold=1.2), 'threshold'),
    (dict(threshold=0.3, hysteresis=1.0), 'hysteresis'),
    (dict(hysteresis=-0.1), 'hysteresis'),
    (dict(engage_frames=0), 'engage_frames'),
    (dict(engage_frames=1.5), 'engage_frames'),
    (dict(min_hold_s=-1.0), 'min_hold_s'),
])
def test_settings_are_validated(kwargs, match):
    with pytest.raises(ValueError, match=match):
        BrakeSettings(**kwargs)
