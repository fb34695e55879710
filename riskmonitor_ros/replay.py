"""Play recorded token bags onto ROS topics with their original timing, as `ros2 bag play` would.

The recorded CDR bytes are published as they are (no decode and re-encode). Timing follows the
MCAP log time, or the header stamp when asked; pause, resume and play-next are services (and
keys on a terminal); /clock can be published for nodes on use_sim_time. Within a bag /clock never
goes back: it holds at the bag time reached while paused and after the bag's end, and a pause
takes no bag time.
"""
from dataclasses import dataclass, field
import importlib
import re
import threading
import time

from mcap_ros2.decoder import DecoderFactory
from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger
import yaml

from riskmonitor_ros import bag, tokens


@dataclass
class PlaySettings:
    """What to play and how."""

    rate: float = 1.0
    loop: bool = False
    topics: list | None = None  # only these (None: all)
    exclude: list = field(default_factory=list)  # not these
    exclude_regex: str = ''
    remap: dict = field(default_factory=dict)  # recorded topic -> published topic
    start_offset_s: float = 0.0  # skip the bag's first seconds
    duration_s: float | None = None  # play at most this much bag time
    clock_hz: float = 0.0  # publish /clock at this rate; 0 = off
    qos_overrides: dict = field(default_factory=dict)  # topic -> {reliability, durability, ...}
    start_paused: bool = False
    timing: str = 'log'  # 'log' (MCAP log time) or 'stamp' (header.stamp)

    def __post_init__(self):
        if not self.rate > 0:
            raise ValueError(f'rate must be > 0, got {self.rate}')
        if self.timing not in ('log', 'stamp'):
            raise ValueError(f"timing must be 'log' or 'stamp', got {self.timing!r}")
        if self.start_offset_s < 0 or (self.duration_s is not None and self.duration_s <= 0):
            raise ValueError('start offset must be >= 0 and duration > 0')
        re.compile(self.exclude_regex)


@dataclass
class PlayReport:
    """What was played."""

    published: dict = field(default_factory=dict)  # published topic -> messages
    loops: int = 0
    truncated: list = field(default_factory=list)  # truncation errors of cut-short bags


def message_class(msg_type):
    """Return the Python class of 'pkg/msg/Type'; BagError when it is not installed."""
    try:
        package, _, name = msg_type.split('/')
        return getattr(importlib.import_module(f'{package}.msg'), name)
    except (ValueError, ImportError, AttributeError):
        raise bag.BagError(f'message type {msg_type!r} is not installed; cannot play it') from None


RELIABILITY = {'reliable': ReliabilityPolicy.RELIABLE,
               'best_effort': ReliabilityPolicy.BEST_EFFORT}
DURABILITY = {'volatile': DurabilityPolicy.VOLATILE,
              'transient_local': DurabilityPolicy.TRANSIENT_LOCAL}
HISTORY = {'keep_last': HistoryPolicy.KEEP_LAST, 'keep_all': HistoryPolicy.KEEP_ALL}
DEFAULT_DEPTH = 10  # rosbag2's, for a recording whose offer does not say (discovery carries none)


def check_qos_override(policies):
    """Raise ValueError unless policies ({policy: value}) is an override the player applies."""
    choices = {'reliability': RELIABILITY, 'durability': DURABILITY, 'history': HISTORY}
    for policy, value in policies.items():
        if policy == 'depth':
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f'depth must be a positive integer, got {value!r}')
        elif policy not in choices:
            raise ValueError(f'unknown QoS policy {policy!r}; known: depth, '
                             f'{", ".join(choices)}')
        elif value not in choices[policy]:
            raise ValueError(f'{policy} must be one of {", ".join(choices[policy])}, '
                             f'got {value!r}')


def qos_from_bag(qos_yaml, override=None):
    """Return the QoSProfile to publish a topic with: the recorded offer, then the override.

    A recorder learns history and depth from no one (DDS discovery does not carry them, so a
    recording says `unknown`, 0): where the recorded offer names none, KEEP_LAST with rosbag2's
    default depth.
    """
    check_qos_override(override or {})
    profiles = yaml.safe_load(qos_yaml) if qos_yaml else None
    recorded = dict(profiles[0]) if profiles else {}
    depth = recorded.get('depth')
    profile = {policy: recorded.get(policy) if recorded.get(policy) in table else default
               for policy, table, default in (('reliability', RELIABILITY, 'reliable'),
                                              ('durability', DURABILITY, 'volatile'),
                                              ('history', HISTORY, 'keep_last'))}
    profile['depth'] = depth if isinstance(depth, int) and depth > 0 else DEFAULT_DEPTH
    profile.update(override or {})
    return QoSProfile(history=HISTORY[profile['history']], depth=profile['depth'],
                      reliability=RELIABILITY[profile['reliability']],
                      durability=DURABILITY[profile['durability']])


class Player:
    """Publish the messages of bags on a node, paced by a wall clock scaled by `rate`."""

    def __init__(self, node, settings):
        self.node = node
        self.s = settings
        self.report = PlayReport()
        self._publishers = {}
        self._clock_pub = node.create_publisher(Clock, '/clock', 10) if settings.clock_hz else None
        self._paused = threading.Event()
        if settings.start_paused:
            self._paused.set()
        self._step = threading.Semaphore(0)
        self._stop = threading.Event()
        self._lock = threading.Lock()
        # (monotonic s, bag ns): that bag time is due at that wall time; paces the current bag
        # and extrapolates /clock while playing. None before and between bags.
        self._timeline = None
        self._held_ns = None  # the bag time /clock holds while not playing (paused, bag ended)
        for name, handler in (('pause', self._on_pause), ('resume', self._on_resume),
                              ('toggle_paused', self._on_toggle), ('play_next', self._on_next)):
            node.create_service(Trigger, f'~/{name}', handler)
        if settings.clock_hz:
            node.create_timer(1.0 / settings.clock_hz, self._publish_clock)

    @property
    def paused(self):
        """Return whether playback is paused."""
        return self._paused.is_set()

    def pause(self):
        """Pause; /clock holds at the bag time reached."""
        with self._lock:
            if not self.paused:
                self._held_ns = self._bag_time_ns()
                self._paused.set()

    def resume(self):
        """Play on from the bag time reached: the pause takes no bag time."""
        with self._lock:
            if self.paused:
                if self._timeline is not None:
                    self._timeline = (time.monotonic(), self._held_ns)
                self._paused.clear()

    def toggle_paused(self):
        """Pause or resume."""
        (self.resume if self.paused else self.pause)()

    def play_next(self):
        """While paused, publish the next message now."""
        if self.paused:
            self._step.release()

    def stop(self):
        """Stop playback at the next message."""
        self._stop.set()
        self._paused.clear()

    def wanted(self, topic):
        """Return whether a recorded topic is played under the filters."""
        s = self.s
        return ((s.topics is None or topic in s.topics) and topic not in s.exclude
                and not (s.exclude_regex and re.search(s.exclude_regex, topic)))

    def advertise(self, infos, delay_s, wait_for=(), timeout_s=60.0):
        """Create the publishers of every topic to play, then give discovery delay_s.

        First wait (up to timeout_s) until each published topic named in wait_for has a
        subscriber; BagError if one of them is not played at all.
        """
        for info in infos:
            for topic, msg_type in info.topics.items():
                if self.wanted(topic):
                    self._publisher(topic, msg_type, info.qos_profiles.get(topic, ''))
        unknown = sorted(set(wait_for) - set(self._publishers))
        if unknown:
            raise bag.BagError(f'cannot wait for {", ".join(unknown)}: not played')
        deadline = time.monotonic() + timeout_s
        while (time.monotonic() < deadline and not self._stop.is_set()
               and any(self._publishers[t].get_subscription_count() == 0 for t in wait_for)):
            time.sleep(0.05)
        time.sleep(delay_s)

    def wait_for_delivery(self, timeout_s=2.0):
        """Wait until reliable subscribers have acknowledged every message; return the late topics.

        Fast DDS sends on its own thread, so a process that exits right after its last publish
        can take the last messages with it.
        """
        deadline = time.monotonic() + timeout_s
        return [topic for topic, pub in self._publishers.items()
                if not pub.wait_for_all_acked(
                    Duration(seconds=max(0.0, deadline - time.monotonic())))]

    def _publisher(self, recorded_topic, msg_type, qos_yaml):
        topic = self.s.remap.get(recorded_topic, recorded_topic)
        pub = self._publishers.get(topic)
        if pub is None:
            qos = qos_from_bag(qos_yaml, self.s.qos_overrides.get(recorded_topic))
            pub = self._publishers[topic] = self.node.create_publisher(
                message_class(msg_type), topic, qos)
        return topic, pub

    def play(self, bag_paths, progress=None):
        """Play the bags one after another (again and again with loop); return the report."""
        while not self._stop.is_set():
            for path in bag_paths:
                self._play_one(path, progress)
                if self._stop.is_set():
                    break
            self.report.loops += 1
            if not self.s.loop:
                break
        return self.report

    def _messages(self, path):
        read = bag.ReadReport()
        decoders = {}
        for m in bag.iter_raw(path, allow_truncated=True, report=read):
            if not self.wanted(m.topic):
                continue
            t = m.log_time_ns
            if self.s.timing == 'stamp':
                t = self._stamp(m, decoders)
            yield t, m
        if read.truncated:
            self.report.truncated.append(read.truncation_error)

    @staticmethod
    def _stamp(m, decoders):
        if m.topic not in decoders:
            decoders[m.topic] = DecoderFactory().decoder_for('cdr', _SchemaText(m.msg_type))
        header = getattr(decoders[m.topic](m.data), 'header', None)
        return m.log_time_ns if header is None else tokens.stamp_to_ns(header.stamp)

    def _play_one(self, path, progress):
        start_ns = end_ns = None
        try:
            for t, m in self._messages(path):
                if start_ns is None:
                    start_ns = t + int(self.s.start_offset_s * 1e9)
                    end_ns = None if self.s.duration_s is None else start_ns + int(
                        self.s.duration_s * 1e9)
                if t < start_ns:
                    continue
                if end_ns is not None and t > end_ns:
                    break
                with self._lock:
                    starting = self._timeline is None
                    if starting:  # the bag's first message is due now
                        self._timeline, self._held_ns = (time.monotonic(), t), t
                if starting and self._clock_pub is not None:
                    self._publish_clock()  # use_sim_time nodes know the time before a message
                if not self._wait(t):
                    return
                self._publish(m)
                if progress is not None:
                    progress.update(1)
        finally:
            with self._lock:  # /clock holds where it got to; the next bag starts its own pace
                self._held_ns = self._bag_time_ns()
                self._timeline = None

    def _wait(self, t):
        """Sleep until bag time t is due, honouring pause and play-next; False when stopped."""
        while not self._stop.is_set():
            if self.paused:
                if self._step.acquire(timeout=0.05):
                    with self._lock:  # play-next: publish now; resume keeps the pace from t
                        self._held_ns = max(self._held_ns, t)
                    return True
                continue
            with self._lock:
                wall, bag_ns = self._timeline
            remaining = wall + (t - bag_ns) * 1e-9 / self.s.rate - time.monotonic()
            if remaining <= 0:
                return True
            time.sleep(min(remaining, 0.05))
        return False

    def _bag_time_ns(self):
        """Return the bag time now, with the lock held: extrapolated while playing, else held."""
        if self._timeline is None or self.paused:
            return self._held_ns
        wall, bag_ns = self._timeline
        return bag_ns + int((time.monotonic() - wall) * self.s.rate * 1e9)

    def _publish(self, m):
        topic, pub = self._publisher(m.topic, m.msg_type, m.qos_yaml)
        pub.publish(m.data)
        self.report.published[topic] = self.report.published.get(topic, 0) + 1

    def _publish_clock(self):
        with self._lock:
            now = self._bag_time_ns()
        if now is not None:
            msg = Clock()
            msg.clock.sec, msg.clock.nanosec = tokens.ns_to_stamp(now)
            self._clock_pub.publish(msg)

    def _on_pause(self, _, response):
        self.pause()
        response.success, response.message = True, 'paused'
        return response

    def _on_resume(self, _, response):
        self.resume()
        response.success, response.message = True, 'playing'
        return response

    def _on_toggle(self, _, response):
        self.toggle_paused()
        response.success, response.message = True, 'paused' if self.paused else 'playing'
        return response

    def _on_next(self, _, response):
        response.success = self.paused
        response.message = 'published the next message' if self.paused else 'not paused'
        if self.paused:
            self.play_next()
        return response


class _SchemaText:
    """The schema object mcap_ros2's decoder factory expects, from the packaged schema text."""

    encoding = 'ros2msg'

    def __init__(self, msg_type):
        self.name = msg_type
        self.data = bag.load_schema(msg_type).encode()
        self.id = 0
