"""The brake policy shared by the online node and offline scoring: when a risk stream brakes.

Engage after `engage_frames` consecutive frames at or over the threshold; once engaged, hold
for at least `min_hold_s` and release only when the risk falls under
threshold * (1 - hysteresis). The hysteresis is relative so that it fits any threshold: a
calibrated risk on rare collisions may brake at a threshold of a few per cent.
Times are the frames' stamps in seconds, online and offline, so that the node and
`riskmonitor score` decide the same on the same frames whatever the replay rate. A stamp that
goes back, or jumps forward by more than `sequence_gap_s`, starts a new sequence (drive): the
policy restarts there, since a gap in the frames is not time through which a brake held.
"""
import dataclasses
from dataclasses import dataclass

# A stamp gap longer than this starts a new sequence (drive): ten frames of a 10 Hz planner.
# Also where training and evaluation cut their bags into drives.
SEQUENCE_GAP_S = 1.0


@dataclass
class BrakeSettings:
    """Parameters of the brake policy."""

    threshold: float = 0.5  # risk at or over this counts towards engaging
    hysteresis: float = 0.2  # release under threshold * (1 - hysteresis)
    engage_frames: int = 1  # consecutive frames over threshold before braking
    min_hold_s: float = 1.0  # shortest brake, so the command does not chatter
    sequence_gap_s: float = SEQUENCE_GAP_S  # a longer stamp gap restarts the policy

    def __post_init__(self):
        validate_brake_settings(self)


def validate_brake_settings(s):
    """Raise ValueError naming the first setting out of range."""
    if not 0.0 <= s.threshold <= 1.0:
        raise ValueError(f'threshold must be in [0, 1], got {s.threshold}')
    if not 0.0 <= s.hysteresis < 1.0:
        raise ValueError(f'hysteresis must be in [0, 1) (a share of the threshold), got '
                         f'{s.hysteresis}')
    if int(s.engage_frames) != s.engage_frames or s.engage_frames < 1:
        raise ValueError(f'engage_frames must be a positive integer, got {s.engage_frames}')
    if not s.min_hold_s >= 0.0:
        raise ValueError(f'min_hold_s must be >= 0, got {s.min_hold_s}')
    if not s.sequence_gap_s > 0.0:
        raise ValueError(f'sequence_gap_s must be > 0, got {s.sequence_gap_s}')


def with_threshold(checkpoint_threshold, threshold=None, settings=None):
    """Return `settings` (default BrakeSettings()) at `threshold`, else the checkpoint's."""
    chosen = float(checkpoint_threshold if threshold is None else threshold)
    return dataclasses.replace(settings or BrakeSettings(), threshold=chosen)


class BrakePolicy:
    """Turn per-frame risks into a brake command with debouncing and hysteresis."""

    def __init__(self, settings):
        self.settings = settings
        self.reset()

    def reset(self):
        """Forget the history: released, no frames over threshold."""
        self.braking = False
        self._over = 0
        self._engaged_at_s = None
        self._last_s = None

    def update(self, risk, now_s, threshold=None):
        """Return the brake command after a frame with `risk` stamped `now_s` (seconds).

        threshold: this frame's, when its risk comes from another model than the settings'
        (the node's fused and token-only frames); default the settings' threshold.
        """
        s = self.settings
        threshold = s.threshold if threshold is None else threshold
        if self._last_s is not None and not 0.0 <= now_s - self._last_s <= s.sequence_gap_s:
            self.reset()  # a new sequence
        self._last_s = now_s
        self._over = self._over + 1 if risk >= threshold else 0
        if not self.braking:
            if self._over >= s.engage_frames:
                self.braking = True
                self._engaged_at_s = now_s
        elif (risk < threshold * (1.0 - s.hysteresis)
              and now_s - self._engaged_at_s >= s.min_hold_s):
            self.braking = False
            self._engaged_at_s = None
        return self.braking


def brake_series(risks, times_s, settings, thresholds=None):
    """Return the brake command for each frame of a risk series (offline scoring).

    thresholds: each frame's (BrakePolicy.update), for a series whose risks come from two
    models (fused and token-only frames); default the settings' threshold throughout.
    """
    policy = BrakePolicy(settings)
    if thresholds is None:
        return [policy.update(float(r), float(t)) for r, t in zip(risks, times_s)]
    return [policy.update(float(r), float(t), float(h))
            for r, t, h in zip(risks, times_s, thresholds)]
