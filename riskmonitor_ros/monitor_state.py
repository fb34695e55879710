"""The online monitor's health: counters, latency percentiles, staleness. ROS-free."""
from collections import Counter, deque

import numpy as np

from riskmonitor_ros.pairing import PairingCounters


class MonitorState:
    """What the node has done since start, for its diagnostics."""

    def __init__(self, n_members, now_s, latency_window=2000):
        self.n_members = n_members
        self.enabled = True
        self.disabled_reason = 'disabled'
        self.frames = 0
        self.rejected = Counter()  # reason -> count
        self.expired = PairingCounters()  # the pairer's counters, refreshed by the node
        self.stale = False
        self.last_rejected_s = None
        self.shifted = 0  # frames whose shift score was over the checkpoint's warning level
        self.last_shifted_s = None
        self._last_scored_s = now_s  # staleness is measured from start until a first frame
        self._latency_ms = deque(maxlen=latency_window)
        self._started_s = now_s
        self._plan_arrivals = deque()  # steady times of the planner's plan-token messages

    def on_scored(self, now_s, latency_ms, shifted=False):
        """Record a scored frame; `shifted`: its tokens are unlike the training frames."""
        if shifted:
            self.shifted += 1
            self.last_shifted_s = now_s
        self.frames += 1
        self._last_scored_s = now_s
        self._latency_ms.append(latency_ms)
        self.stale = False

    def on_plan_message(self, now_s, window_s):
        """Record a plan-token message from the planner (valid or not), for its frame rate;
        times older than window_s are let go."""
        self._plan_arrivals.append(now_s)
        while self._plan_arrivals[0] < now_s - window_s:
            self._plan_arrivals.popleft()

    def frame_rate(self, now_s, window_s):
        """Return the planner's plan-token messages per second over the last window_s (over
        the time since start while that is shorter), as diagnostic_updater's FrequencyStatus
        counts events over its window."""
        while self._plan_arrivals and self._plan_arrivals[0] < now_s - window_s:
            self._plan_arrivals.popleft()
        span = min(window_s, now_s - self._started_s)
        return len(self._plan_arrivals) / span if span > 0 else 0.0

    def on_rejected(self, reason, now_s):
        """Record a refused message."""
        self.rejected[reason] += 1
        self.last_rejected_s = now_s

    def is_stale(self, now_s, timeout_s):
        """Return whether no frame was scored for longer than timeout_s."""
        return now_s - self._last_scored_s > timeout_s

    def enter_stale(self):
        """Mark the inputs stale; return True on the transition (to log it once)."""
        was, self.stale = self.stale, True
        return not was

    def set_enabled(self, enabled, now_s, reason='disabled'):
        """Enable or disable the monitor (reason: what /diagnostics says while disabled, e.g.
        'inactive' for a managed node); the staleness clock restarts."""
        self.enabled = bool(enabled)
        self.disabled_reason = reason
        self.stale = False
        self._last_scored_s = now_s

    def invalid_recently(self, now_s, window_s):
        """Return whether a message was refused within the last window_s."""
        return self.last_rejected_s is not None and now_s - self.last_rejected_s <= window_s

    def shifted_recently(self, now_s, window_s):
        """Return whether a shifted frame was scored within the last window_s."""
        return self.last_shifted_s is not None and now_s - self.last_shifted_s <= window_s

    def latency_percentiles(self):
        """Return (p50, p99) of the recent processing latencies in ms, NaN before any frame."""
        if not self._latency_ms:
            return float('nan'), float('nan')
        p50, p99 = np.percentile(np.fromiter(self._latency_ms, float), [50, 99])
        return float(p50), float(p99)
