"""What `riskmonitor watch` shows: the state it keeps of a running node, and its rendering.

ROS-free: the watch node feeds WatchState with plain values (risk, brake, diagnostic key/values)
and render() turns a state into the lines of one screen, so both are tested without a graph.
"""
from collections import deque
from dataclasses import dataclass, field
import time

SPARK = '▁▂▃▄▅▆▇█'
LEVELS = {0: 'OK', 1: 'WARN', 2: 'ERROR', 3: 'STALE'}  # diagnostic_msgs/DiagnosticStatus
HISTORY = 60  # frames in the sparkline
RATE_WINDOW_S = 5.0  # the frame rate is measured over the frames of the last 5 s
STALE_AFTER_S = 1.0  # a frame older than this shows in the fault colour (the node's timeout_s)
_ANSI = {'green': '32', 'yellow': '33', 'red': '31', 'magenta': '35', 'dim': '2', 'bold': '1',
         'alarm': '1;97;41'}
LEVEL_COLOURS = {'OK': 'green', 'WARN': 'yellow', 'ERROR': 'red', 'STALE': 'magenta'}


@dataclass
class WatchState:
    """The latest outputs of one riskmonitor node, with receive times (monotonic seconds)."""

    node: str
    started_s: float = field(default_factory=time.monotonic)
    risks: deque = field(default_factory=lambda: deque(maxlen=HISTORY))
    frame_times_s: deque = field(default_factory=lambda: deque(maxlen=1000))
    frames_seen: int = 0
    brake: bool | None = None
    brake_since_s: float | None = None
    frame: dict = field(default_factory=dict)  # the last ~/status values of a scored frame
    fault: str = ''  # the last ~/status fault (stale / invalid) since the last scored frame
    fault_message: str = ''
    level: str = ''  # of the last /diagnostics status of this node
    level_message: str = ''
    health: dict = field(default_factory=dict)
    health_s: float | None = None

    def on_risk(self, risk, now_s):
        """Record a ~/risk message: one scored frame."""
        self.risks.append(float(risk))
        self.frame_times_s.append(now_s)
        self.frames_seen += 1
        self.fault = ''

    def on_brake(self, braking, now_s):
        """Record a ~/brake message."""
        braking = bool(braking)
        if braking and not self.brake:
            self.brake_since_s = now_s
        self.brake = braking

    def on_status(self, level, message, values, now_s):
        """Record a ~/status message: a scored frame's values, or a fault with no risk."""
        if 'fault' in values:
            self.fault, self.fault_message = values['fault'], message
        else:
            self.frame = dict(values)

    def on_diagnostics(self, level, message, values, now_s):
        """Record the node's /diagnostics status."""
        self.level = LEVELS.get(int(level), str(level))
        self.level_message = message
        self.health = dict(values)
        self.health_s = now_s

    def rate_hz(self, now_s):
        """Return the frame rate over the last RATE_WINDOW_S, 0 without two recent frames."""
        recent = [t for t in self.frame_times_s if now_s - t <= RATE_WINDOW_S]
        if len(recent) < 2 or recent[-1] <= recent[0]:
            return 0.0
        return (len(recent) - 1) / (recent[-1] - recent[0])


def sparkline(values, low=0.0, high=1.0):
    """Return one block character per value, scaled from low to high."""
    span = (high - low) or 1.0
    top = len(SPARK) - 1
    return ''.join(SPARK[min(top, max(0, round((v - low) / span * top)))] for v in values)


def _colour(text, name, enabled):
    return f'\x1b[{_ANSI[name]}m{text}\x1b[0m' if enabled and name else text


def _number(values, key, fmt='{:.1f}', missing='-'):
    try:
        return fmt.format(float(values[key]))
    except (KeyError, ValueError):
        return missing


def probability(value):
    """Return a calibrated risk readably: three decimals, or two digits under 0.001."""
    return f'{value:.3f}' if value >= 0.001 or value == 0 else f'{value:.1e}'


def _duration(values, key):
    """Return a millisecond value as ms, or as s or days when large (a replayed bag's age)."""
    try:
        ms = float(values[key])
    except (KeyError, ValueError):
        return '-'
    if abs(ms) < 10_000:
        return f'{ms:.1f} ms'
    return f'{ms / 1e3:.1f} s' if abs(ms) < 86_400_000 else f'{ms / 86_400_000:.1f} days'


def _rejected(health):
    reasons = [(k[len('rejected_'):], v) for k, v in health.items()
               if k.startswith('rejected_') and v not in ('0', 0)]
    return ', '.join(f'{reason} {count}' for reason, count in reasons) or 'none'


def render(state, now_s, colour=False, clock=None):
    """Return the screen for a state as a list of lines (ANSI colours if colour)."""
    c = lambda text, name: _colour(text, name, colour)  # noqa: E731
    frame, health = state.frame, state.health
    threshold = _number(frame, 'threshold', '{:.3f}', '')
    lines = [c(f'riskmonitor watch  {state.node}', 'bold')
             + (f'   {clock}' if clock else '')]
    if state.risks:
        risk = state.risks[-1]
        level = float(threshold) if threshold else 0.5
        hue = 'red' if risk >= level else 'yellow' if risk >= 0.8 * level else 'green'
        lines.append(f'risk      {c(probability(risk), hue)}   threshold {threshold or "-"}')
        lines.append(f'history   {sparkline(state.risks)}  last {len(state.risks)} frames')
    else:
        lines.append(f'risk      {c("no frame yet", "dim")}   threshold {threshold or "-"}')
        lines.append('history')
    members = sorted((k for k in frame if k.startswith('member_') and k.endswith('_risk')),
                     key=lambda k: int(k.split('_')[1]) if k.split('_')[1].isdigit() else 0)
    if members:
        lines.append('members   ' + ' '.join(probability(float(frame[k])) for k in members))
    horizons = [(k[len('risk_within_'):-1], frame[k]) for k in frame
                if k.startswith('risk_within_') and k.endswith('s')]
    if horizons:
        lines.append('within    ' + '   '.join(f'{h} s {probability(float(v))}'
                                               for h, v in horizons))
    if 'warning' in frame:
        lines.append('warning   ' + (c(' WARNING ', 'yellow') if frame['warning'] == 'true'
                                     else 'off'))
    if 'shift_score' in frame:
        shifted = frame.get('shifted') == 'true'
        lines.append(f'shift     {_number(frame, "shift_score", "{:.2f}")}   '
                     + (c('tokens unlike the training frames', 'yellow') if shifted
                        else 'like the training frames'))
    if state.brake is None:
        brake = c('unknown', 'dim')
    elif state.brake:
        held = f' for {now_s - state.brake_since_s:.1f} s' if state.brake_since_s else ''
        brake = c(' BRAKE ', 'alarm') + held
    else:
        brake = c('released', 'green')
    if state.fault:
        brake += '  ' + c(f'fault: {state.fault} ({state.fault_message})', 'red')
    lines.append(f'brake     {brake}')
    if state.frame_times_s:
        age_s = now_s - state.frame_times_s[-1]
        age = c(f'{age_s:.1f} s ago', 'red' if age_s > STALE_AFTER_S else '')
    else:
        age = c('never', 'dim')
    frames = health.get('frames', state.frames_seen)
    lines.append(f'rate      {state.rate_hz(now_s):.1f} Hz   last frame {age}   '
                 f'frames {frames}')
    lines.append(f'latency   last {_number(frame, "latency_ms", "{:.2f}")} ms   '
                 f'p50 {_number(health, "latency_p50_ms", "{:.2f}")} ms   '
                 f'p99 {_number(health, "latency_p99_ms", "{:.2f}")} ms   '
                 f'input age {_duration(frame, "input_age_ms")}')
    if state.level:
        since = f'   (diagnostics {now_s - state.health_s:.1f} s ago)'
        lines.append(f'health    {c(state.level, LEVEL_COLOURS.get(state.level, ""))}  '
                     f'{state.level_message}{since}')
    else:
        lines.append(f'health    {c("no /diagnostics yet", "dim")}')
    lines.append(f'rejected  {health.get("rejected", "-")} ({_rejected(health)})')
    lines.append(f'pairing   unmatched {health.get("unmatched", "-")}   late '
                 f'{health.get("late", "-")}   duplicates {health.get("duplicates", "-")}   '
                 f'resets {health.get("resets", "-")}')
    return lines
