"""Token bags: rosbag2 (Jazzy) bag directories with one zstd-chunked, indexed MCAP file.

A bag directory holds metadata.yaml (rosbag2 metadata version 9) and <dirname>_0.mcap, laid
out as rosbag2's MCAP storage plugin writes them: profile 'ros2', 'ros2msg' schemas with the
full definition text, 'cdr' channels with offered_qos_profiles and topic_type_hash metadata and
a 'rosbag2' metadata record holding the serialized bag metadata. Reading validates chunk CRCs;
a file without summary (a killed writer) is read linearly, in file order. No ROS import.

All reading goes through the mcap and mcap_ros2 packages: this module holds no MCAP or CDR
parser of its own. Frames (iter_frames) are what training, evaluation and scoring read.
"""
import contextlib
from dataclasses import dataclass, field
import functools
import glob
import io
from operator import attrgetter
import os
from pathlib import Path
import re
import sys

from mcap.data_stream import ReadDataStream
from mcap.exceptions import RecordLengthLimitExceeded
from mcap.reader import SeekingReader
from mcap.records import Channel, Chunk, Message, Metadata, Schema
from mcap.stream_reader import breakup_chunk, StreamReader
from mcap.writer import CompressionType, Writer
from mcap_ros2._dynamic import serialize_dynamic
from mcap_ros2.decoder import DecoderFactory
import numpy as np
import yaml

from riskmonitor_ros import tokens

PLAN_TOKEN_TOPIC = '/planner/plan_token'
MOTION_TOKENS_TOPIC = '/planner/motion_tokens'
COLLISION_LOSS_TOPIC = '/planner/collision_loss'
TOKEN_TOPICS = (PLAN_TOKEN_TOPIC, MOTION_TOKENS_TOPIC, COLLISION_LOSS_TOPIC)
# 1 x N_T: the collision loss at each step of the plan (it sums to the frame's collision loss);
# the labels of the time-to-collision horizons. Optional: bags without it train no horizons.
COLLISION_LOSS_STEPS_TOPIC = '/planner/collision_loss_steps'
# The planner's own perceived / predicted outputs, which the prediction-driven baselines read.
PLAN_WAYPOINTS_TOPIC = '/planner/plan_waypoints'  # N_T x 2, ego frame, m
AGENT_TRAJECTORIES_TOPIC = '/planner/agent_trajectories'  # (N_a * N_m) x (N_T * 2), agent-major
MODE_SCORES_TOPIC = '/planner/mode_scores'  # N_a x N_m probabilities
AGENT_BOXES_TOPIC = '/planner/agent_boxes'  # N_a x 5: x, y, length, width, heading (ego frame)
PREDICTION_TOPICS = (PLAN_WAYPOINTS_TOPIC, AGENT_TRAJECTORIES_TOPIC, MODE_SCORES_TOPIC,
                     AGENT_BOXES_TOPIC)
IMAGE_TYPE = 'sensor_msgs/msg/Image'
METADATA_VERSION = 9
ROS_DISTRO = 'jazzy'
MAX_PENDING_STAMPS = 10_000
# Untrusted files: what a bag may declare before anything of that size is read or allocated.
# A record (a chunk, compressed) and a chunk's uncompressed contents: 256 MiB, four times the
# token contract's largest tensor (tokens.MAX_TENSOR_BYTES). metadata.yaml: 16 MiB.
MAX_RECORD_BYTES = 256 * 2**20
MAX_METADATA_BYTES = 16 * 2**20
# An MCAP metadata record written when a bag is opened, so a bag whose writer was killed
# (no summary, no metadata.yaml) still tells its custom_data.
EARLY_CUSTOM_DATA = 'riskmonitor_ros.custom_data'
SCHEMA_DIR = Path(__file__).resolve().parent / 'msg_schemas'
_MAGIC = b'\x89MCAP0\r\n'
_MSG_TYPE_RE = re.compile(r'^[A-Za-z]\w*/msg/[A-Za-z]\w*$')
# RIHS01 hashes from the type-description .json files of ROS Jazzy, as printed by
# scripts/gen_msg_schemas.py; the tests cross-check them against rosbags.
TYPE_HASHES = {
    'sensor_msgs/msg/Image':
        'RIHS01_d31d41a9a4c4bc8eae9be757b0beed306564f7526c88ea6a4588fb9582527d47',
    'std_msgs/msg/Float32':
        'RIHS01_7170d3d8f841f7be3172ce5f4f59f3a4d7f63b0447e8b33327601ad64d83d6e2',
    'std_msgs/msg/Bool':
        'RIHS01_feb91e995ff9ebd09c0cb3d2aed18b11077585839fb5db80193b62d74528f6c9',
    'diagnostic_msgs/msg/DiagnosticArray':
        'RIHS01_5a8a36efb05fb25070fa0fb3810290c0e6cd4862b54a8fb975a1ee8dc55a333e',
    'visualization_msgs/msg/MarkerArray':
        'RIHS01_86cb8800b6fb05b5eff1abd7a56f62a5641d3ae9a1c29e78e67e704f1d067dcf',
}
# What rmw reports for a default reliable publisher; durations are RMW_DURATION_INFINITE.
_INFINITE = {'sec': 9223372036, 'nsec': 854775807}
DEFAULT_QOS = [{
    'history': 'keep_last', 'depth': 10, 'reliability': 'reliable', 'durability': 'volatile',
    'deadline': _INFINITE, 'lifespan': _INFINITE, 'liveliness': 'automatic',
    'liveliness_lease_duration': _INFINITE, 'avoid_ros_namespace_conventions': False}]
# custom_data keys a token bag uses to describe the planner that produced it.
META_D = 'riskmonitor.d'
META_N_MODES = 'riskmonitor.n_modes'
META_PLANNER = 'riskmonitor.planner'


class BagError(Exception):
    """A token bag cannot be written or read."""


class _Dumper(yaml.SafeDumper):
    def ignore_aliases(self, data):
        return True  # plain YAML: no &id anchors for the shared QoS and time mappings


def _dump_yaml(data):
    return yaml.dump(data, Dumper=_Dumper, sort_keys=False, default_flow_style=False)


def dump_qos(profiles) -> str:
    """Return QoS profiles as the YAML string rosbag2 stores in MCAP channel metadata."""
    return _dump_yaml(list(profiles)).strip()


def _schema_dirs():
    prefixes = os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) + [sys.prefix]
    return [SCHEMA_DIR] + [Path(p, 'share', 'riskmonitor_ros', 'msg_schemas') for p in prefixes
                           if p]


@functools.lru_cache(maxsize=None)
def load_schema(msg_type: str) -> str:
    """Return the full rosbag2 schema text of msg_type from msg_schemas/."""
    if not _MSG_TYPE_RE.match(msg_type):
        raise BagError(f'{msg_type!r} is not a message type name like {IMAGE_TYPE}')
    name = msg_type.replace('/', '__') + '.msg'
    for path in (d / name for d in _schema_dirs()):
        if path.is_file():
            return path.read_text(encoding='utf-8')
    raise BagError(f'no schema for {msg_type}: no {name} in '
                   f'{", ".join(map(str, _schema_dirs()))} (see scripts/gen_msg_schemas.py)')


@dataclass
class Frame:
    """Tensors of one planner frame, by topic."""

    stamp_ns: int
    tensors: dict[str, np.ndarray]


@dataclass
class _Topic:
    channel_id: int
    msg_type: str
    qos: list
    type_hash: str
    count: int = 0


# MCAP chunk compressions. zstd makes the smallest files; planner activations are float noise
# to a compressor (zstd saves a few per cent on them) and its decompression is half the cost
# of reading such a bag, so lz4 or none read faster at nearly the same size.
COMPRESSIONS = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4,
                'none': CompressionType.NONE}


class BagWriter:
    """Write a token bag directory; use as a context manager or call close()."""

    def __init__(self, path, custom_data: dict[str, str] | None = None, overwrite: bool = False,
                 chunk_size: int = 1024 * 1024, compression: str = 'zstd'):
        if compression not in COMPRESSIONS:
            raise ValueError(f'compression must be one of {sorted(COMPRESSIONS)}, got '
                             f'{compression!r}')
        self.path = Path(path)
        self.custom_data = {str(k): str(v) for k, v in (custom_data or {}).items()}
        if self.path.exists():
            if not overwrite:
                raise BagError(f'{self.path}: already exists (pass overwrite=True to replace it)')
            contents = list(self.path.iterdir()) if self.path.is_dir() else [self.path]
            if any(p.name != 'metadata.yaml' and p.suffix != '.mcap' for p in contents):
                raise BagError(f'{self.path}: refusing to overwrite what is not a bag directory')
            for p in contents:
                p.unlink()
        self.path.mkdir(parents=True, exist_ok=True)
        self.mcap_path = self.path / f'{self.path.name}_0.mcap'
        self._stream = open(self.mcap_path, 'wb')
        self._writer = Writer(self._stream, chunk_size=chunk_size,
                              compression=COMPRESSIONS[compression])
        self._writer.start(profile='ros2', library='riskmonitor_ros (mcap-python)')
        if self.custom_data:
            self._writer.add_metadata(EARLY_CUSTOM_DATA, dict(self.custom_data))
        self._stream.flush()  # a writer killed now still leaves an MCAP file (no messages)
        self._schemas = {}  # msg_type -> (schema id, CDR encoder)
        self._topics: dict[str, _Topic] = {}
        self._start_ns = self._end_ns = None
        self._closed = False

    def __enter__(self):
        return self

    def __exit__(self, *exc_info):
        self.close()

    def _topic(self, topic, msg_type, qos_yaml=None, type_hash=None):
        info = self._topics.get(topic)
        if info is not None:
            if info.msg_type != msg_type:
                raise BagError(f'{self.mcap_path}: topic {topic} is {info.msg_type}, not '
                               f'{msg_type}')
            return info
        if msg_type not in self._schemas:
            text = load_schema(msg_type)
            schema_id = self._writer.register_schema(msg_type, 'ros2msg', text.encode())
            self._schemas[msg_type] = (schema_id, serialize_dynamic(msg_type, text)[msg_type])
        qos = DEFAULT_QOS if qos_yaml is None else yaml.safe_load(qos_yaml)
        if not isinstance(qos, list) or not all(isinstance(p, dict) for p in qos):
            raise BagError(f'{self.mcap_path}: qos_yaml of {topic} is not a list of profiles')
        type_hash = TYPE_HASHES.get(msg_type, '') if type_hash is None else type_hash
        channel_id = self._writer.register_channel(
            topic, 'cdr', self._schemas[msg_type][0],
            {'offered_qos_profiles': dump_qos(qos), 'topic_type_hash': type_hash})
        info = self._topics[topic] = _Topic(channel_id, msg_type, qos, type_hash)
        return info

    def write_array(self, topic: str, array, stamp_ns: int, log_time_ns: int | None = None,
                    frame_id: str = ''):
        """Write a tensor as a token-contract Image; the log time defaults to the stamp."""
        try:
            msg = tokens.array_to_image_dict(array, stamp_ns, frame_id)
        except tokens.TokenContractError as exc:
            raise tokens.TokenContractError(exc.what, topic, stamp_ns) from exc
        log_time_ns = stamp_ns if log_time_ns is None else log_time_ns
        self.write_message(topic, IMAGE_TYPE, msg, log_time_ns)

    def write_frame(self, stamp_ns: int, tensors: dict[str, np.ndarray], log_time_ns=None):
        """Write every tensor of one planner frame under the same stamp."""
        for topic, array in tensors.items():
            self.write_array(topic, array, stamp_ns, log_time_ns)

    def write_message(self, topic: str, msg_type: str, message: dict, log_time_ns: int,
                      publish_time_ns=None):
        """Serialize a message (dict or attribute object) of a type with a schema; write it."""
        info = self._topic(topic, msg_type)
        try:
            data = self._schemas[msg_type][1](message)
        except (AttributeError, KeyError, TypeError, ValueError) as exc:
            raise BagError(f'{self.mcap_path}: cannot serialize {message!r:.80} as a {msg_type} '
                           f'for {topic}: {_one_line(exc)}') from exc
        self._add(info, data, log_time_ns, publish_time_ns)

    def write_serialized(self, topic: str, msg_type: str, data: bytes, log_time_ns: int,
                         publish_time_ns=None, qos_yaml: str | None = None,
                         type_hash: str | None = None):
        """Write an already CDR-serialized message, as a recorder receives it."""
        info = self._topic(topic, msg_type, qos_yaml, type_hash)
        self._add(info, bytes(data), log_time_ns, publish_time_ns)

    def _add(self, info, data, log_time_ns, publish_time_ns):
        log_time_ns = int(log_time_ns)
        if self._closed or log_time_ns < 0:
            raise BagError(f'{self.mcap_path}: writer closed or log time {log_time_ns} < 0')
        publish = log_time_ns if publish_time_ns is None else int(publish_time_ns)
        self._writer.add_message(info.channel_id, log_time_ns, data, publish, info.count)
        info.count += 1
        if self._start_ns is None or log_time_ns < self._start_ns:
            self._start_ns = log_time_ns
        if self._end_ns is None or log_time_ns > self._end_ns:
            self._end_ns = log_time_ns

    def metadata(self) -> dict:
        """Return the rosbag2 v9 bag metadata (the rosbag2_bagfile_information mapping)."""
        count = sum(t.count for t in self._topics.values())
        start = self._start_ns or 0
        duration = {'nanoseconds': (self._end_ns - start) if count else 0}
        starting_time = {'nanoseconds_since_epoch': start}
        topics = [{'topic_metadata': {
            'name': name, 'type': t.msg_type, 'serialization_format': 'cdr',
            'offered_qos_profiles': t.qos, 'type_description_hash': t.type_hash},
            'message_count': t.count} for name, t in self._topics.items()]
        return {
            'version': METADATA_VERSION, 'storage_identifier': 'mcap', 'duration': duration,
            'starting_time': starting_time, 'message_count': count,
            'topics_with_message_count': topics, 'compression_format': '',
            'compression_mode': '', 'relative_file_paths': [self.mcap_path.name],
            'files': [{'path': self.mcap_path.name, 'starting_time': starting_time,
                       'duration': duration, 'message_count': count}],
            'custom_data': dict(self.custom_data), 'ros_distro': ROS_DISTRO}

    def flush(self):
        """Write the chunk in progress and hand every byte to the OS: a writer killed after
        this loses nothing written before it."""
        if not self._closed:
            self._writer.flush()

    def close(self):
        """Finish the MCAP summary and write metadata.yaml; idempotent."""
        if self._closed:
            return
        self._closed = True
        metadata = self.metadata()
        try:
            # rosbag2 reads the metadata version (hence the QoS format) from this record.
            self._writer.add_metadata('rosbag2', {'serialized_metadata': _dump_yaml(metadata)})
            self._writer.finish()
        finally:
            self._stream.close()
        (self.path / 'metadata.yaml').write_text(
            _dump_yaml({'rosbag2_bagfile_information': metadata}), encoding='utf-8')

    def abandon(self):
        """Close the file as it is, after a failed write (the disk full): no summary, no
        metadata.yaml; the chunks written before stay readable as a truncated bag."""
        if self._closed:
            return
        self._closed = True
        try:
            self._stream.close()
        except OSError:  # the buffered tail of the chunk in flight does not fit either
            pass


@dataclass
class BagInfo:
    """What a bag holds, from metadata.yaml or the MCAP summary."""

    path: Path
    mcap_paths: list[Path]
    custom_data: dict[str, str]
    topics: dict[str, str]
    message_counts: dict[str, int]
    start_ns: int
    end_ns: int
    qos_profiles: dict[str, str] = field(default_factory=dict)  # topic -> offered QoS YAML


@dataclass
class ReadReport:
    """What reading a bag met: counts, incomplete frames and truncation."""

    messages: int = 0
    frames: int = 0
    incomplete_frames: int = 0
    missing: dict[str, int] = field(default_factory=dict)
    truncated: bool = False
    truncation_error: str = ''


def _load_metadata(meta_path):
    size = meta_path.stat().st_size
    if size > MAX_METADATA_BYTES:
        raise BagError(f'{meta_path}: {size} bytes, over the {MAX_METADATA_BYTES} byte limit of '
                       'a metadata.yaml (not read)')
    try:
        # safe_load: a YAML tag that would build a Python object is an error, never code run.
        meta = yaml.safe_load(meta_path.read_text(encoding='utf-8'))['rosbag2_bagfile_information']
        if meta['storage_identifier'] != 'mcap':
            raise BagError(f'{meta_path}: storage {meta["storage_identifier"]!r} is not mcap')
        topics = {str(t['topic_metadata']['name']): str(t['topic_metadata']['type'])
                  for t in meta['topics_with_message_count']}
        counts = {str(t['topic_metadata']['name']): int(t['message_count'])
                  for t in meta['topics_with_message_count']}
        qos = {str(t['topic_metadata']['name']): _qos_text(t['topic_metadata'].get(
            'offered_qos_profiles')) for t in meta['topics_with_message_count']}
        start = int(meta['starting_time']['nanoseconds_since_epoch'])
        files = [meta_path.parent / str(p) for p in meta['relative_file_paths']]
        outside = [str(p) for p, f in zip(meta['relative_file_paths'], files)
                   if meta_path.parent.resolve() not in f.resolve().parents]
        if outside:
            raise BagError(f'{meta_path}: relative_file_paths outside the bag directory: '
                           + ', '.join(outside))
        return BagInfo(meta_path.parent, files,
                       {str(k): str(v) for k, v in (meta.get('custom_data') or {}).items()},
                       topics, counts, start, start + int(meta['duration']['nanoseconds']), qos)
    except (OSError, UnicodeDecodeError, yaml.YAMLError, AttributeError, KeyError, TypeError,
            ValueError) as exc:
        raise BagError(f'{meta_path}: malformed rosbag2 metadata ({type(exc).__name__}: '
                       f'{_one_line(exc)})') from exc


def _qos_text(profiles):
    """Return offered_qos_profiles as YAML text (v9 stores a list, older versions a string)."""
    if profiles is None:
        return ''
    return profiles if isinstance(profiles, str) else dump_qos(profiles)


def _resolve(path):
    """Return (BagInfo of metadata.yaml or None, MCAP paths) of a bag dir or an MCAP file."""
    path = Path(path)
    if path.is_file():
        return None, [path]
    if not path.is_dir():
        raise BagError(f'{path}: no such bag directory or MCAP file')
    info = _load_metadata(path / 'metadata.yaml') if (path / 'metadata.yaml').is_file() else None
    files = info.mcap_paths if info else sorted(path.glob('*.mcap'))
    if not files:
        raise BagError(f'{path}: not a bag: no metadata.yaml and no .mcap file')
    for p in files:
        if not p.is_file():
            raise BagError(f'{p}: listed in {path / "metadata.yaml"} but missing')
    return info, files


def _is_bag_dir(path):
    return (path / 'metadata.yaml').is_file() or any(path.glob('*.mcap'))


def find_bags(spec):
    """Return the bags a command-line argument names, in path order.

    A bag (a directory with metadata.yaml or .mcap files, or an MCAP file) is itself; another
    directory is every bag in its tree; a glob pattern (*, ?, [...]; ** for any depth) is every
    bag of its matches. BagError when it names none.
    """
    if glob.has_magic(str(spec)):
        matches = sorted(glob.glob(str(spec), recursive=True))
        if not matches:
            raise BagError(f'{spec}: matches no file or directory')
        found = [b for m in matches for b in _bags_in(Path(m))]
        if not found:
            raise BagError(f'{spec}: matches no bag (a directory with metadata.yaml or .mcap '
                           'files, or an .mcap file)')
        return list(dict.fromkeys(found))  # a bag under two matches, once
    path = Path(spec)
    if path.is_file():
        return [path]
    if not path.is_dir():
        raise BagError(f'{path}: no such bag directory or MCAP file')
    found = _bags_in(path)
    if not found:
        raise BagError(f'{path}: no bag under it (a directory with metadata.yaml or .mcap '
                       'files)')
    return found


def _bags_in(path):
    """Return the bags at or under a path, in path order (an .mcap file, a bag, a tree)."""
    if path.is_file():
        return [path] if path.suffix == '.mcap' else []
    if _is_bag_dir(path):
        return [path]
    found = []
    for root, dirs, _ in os.walk(path):
        dirs.sort()
        bags = [d for d in dirs if _is_bag_dir(Path(root, d))]
        found += [Path(root, d) for d in bags]
        dirs[:] = [d for d in dirs if d not in bags]  # a bag's own subdirectories are its
    return sorted(found)


def _has_footer(stream, path):
    """Return whether an MCAP file ends in magic (is complete); BagError if it is not MCAP."""
    head = stream.read(len(_MAGIC))
    if not head:
        raise BagError(f'{path}: empty file (its writer stopped before writing anything)')
    if head != _MAGIC:
        raise BagError(f'{path}: not an MCAP file (bad magic {head!r})')
    size = stream.seek(0, os.SEEK_END)
    stream.seek(max(size - len(_MAGIC), len(_MAGIC)))
    complete = stream.read() == _MAGIC
    stream.seek(0)
    return complete


def _one_line(exc, limit=300):
    """Return an exception's text on one line (YAML and struct errors span several), cut."""
    text = ' '.join(str(exc).split())
    return text if len(text) <= limit else text[:limit - 3] + '...'


def _corrupt(path, exc):
    if isinstance(exc, RecordLengthLimitExceeded):
        return BagError(f'{path}: an MCAP record declares more than the {MAX_RECORD_BYTES} byte '
                        f'limit (not read: {_one_line(exc)})')
    return BagError(f'{path}: corrupt MCAP data ({type(exc).__name__}: {_one_line(exc)})')


def read_info(path, allow_truncated=False) -> BagInfo:
    """Return what a bag holds, from metadata.yaml if present, else from the MCAP summary.

    A file cut short (no summary) is refused unless allow_truncated, which scans what it holds.
    """
    info, files = _resolve(path)
    if info is not None:
        return info
    info = BagInfo(Path(path), files, {}, {}, {}, 0, 0)
    times = []
    for p in files:
        with open(p, 'rb') as stream:
            complete = _has_footer(stream, p)
        if not complete:
            if not allow_truncated:
                raise BagError(f'{p}: file is truncated (no MCAP footer); read what it holds '
                               'with --allow-truncated (allow_truncated=True)')
            times += _scan_truncated(p, info)
            continue
        with open(p, 'rb') as stream:
            try:
                reader = open_reader(stream)
                summary = reader.get_summary()
                if summary is None or summary.statistics is None:
                    raise BagError(f'{p}: MCAP file without summary statistics')
                stats = summary.statistics
                for record in reader.iter_metadata():
                    _take_custom_data(record, info)
            except BagError:
                raise
            except Exception as exc:  # mcap raises many unrelated types on corrupt input
                raise _corrupt(p, exc) from exc
        for cid, channel in summary.channels.items():
            schema = summary.schemas.get(channel.schema_id)
            info.topics[channel.topic] = schema.name if schema else ''
            info.qos_profiles[channel.topic] = channel.metadata.get('offered_qos_profiles', '')
            info.message_counts[channel.topic] = (info.message_counts.get(channel.topic, 0)
                                                  + stats.channel_message_counts.get(cid, 0))
        if stats.message_count:
            times += [stats.message_start_time, stats.message_end_time]
    info.start_ns, info.end_ns = (min(times), max(times)) if times else (0, 0)
    return info


def _take_custom_data(record, info):
    if record.name == 'rosbag2':
        stored = yaml.safe_load(record.metadata.get('serialized_metadata', '{}'))
        info.custom_data.update(stored.get('custom_data') or {})
    elif record.name == EARLY_CUSTOM_DATA:
        info.custom_data.update(record.metadata)


def _scan_truncated(path, info):
    """Count the readable messages of a file cut short; return their first and last log time."""
    schemas, channels, times = {}, {}, []
    with open(path, 'rb') as stream:
        try:
            for record in stream_records(stream):
                if isinstance(record, Schema):
                    schemas[record.id] = record.name
                elif isinstance(record, Channel):
                    channels[record.id] = record
                    info.topics[record.topic] = schemas.get(record.schema_id, '')
                    info.qos_profiles[record.topic] = record.metadata.get(
                        'offered_qos_profiles', '')
                elif isinstance(record, Message):
                    topic = channels[record.channel_id].topic
                    info.message_counts[topic] = info.message_counts.get(topic, 0) + 1
                    times = [min(times[0], record.log_time), max(times[1], record.log_time)
                             ] if times else [record.log_time, record.log_time]
                elif isinstance(record, Metadata):
                    _take_custom_data(record, info)
        except Exception:  # mcap raises many types at the cut; what came before is counted
            pass
    return times


def open_reader(stream, validate_crcs=False):
    """Return an indexed MCAP reader that refuses records over MAX_RECORD_BYTES unread."""
    return SeekingReader(stream, validate_crcs=validate_crcs,
                         record_size_limit=MAX_RECORD_BYTES)


def stream_records(stream):
    """Yield the records of an MCAP stream in file order, CRC-checked, a chunk's own records in
    its place: no record over MAX_RECORD_BYTES is read, no chunk over it decompressed."""
    reader = StreamReader(stream, validate_crcs=True, emit_chunks=True,
                          record_size_limit=MAX_RECORD_BYTES)
    for record in reader.records:
        if isinstance(record, Chunk):
            check_chunk_size(record.uncompressed_size, getattr(stream, 'name', 'MCAP stream'))
            yield from breakup_chunk(record, validate_crc=True)
        else:
            yield record


def check_chunk_size(uncompressed_size, path):
    """Refuse a chunk that says it decompresses to over MAX_RECORD_BYTES (BagError)."""
    if uncompressed_size > MAX_RECORD_BYTES:
        raise BagError(f'{path}: a chunk declares {uncompressed_size} uncompressed bytes, over '
                       f'the {MAX_RECORD_BYTES} byte limit (not read)')


def _iter_linear(stream, topics):
    """Yield (schema, channel, message) in file order, CRC-checked, without a summary."""
    schemas, channels = {}, {}
    for record in stream_records(stream):
        if isinstance(record, (Schema, Channel)):
            (schemas if isinstance(record, Schema) else channels)[record.id] = record
        elif isinstance(record, Message):
            channel = channels[record.channel_id]
            if topics is None or channel.topic in topics:
                yield schemas.get(channel.schema_id), channel, record


def ordered_chunks(summary):
    """Return the chunk indexes of an MCAP summary in file order if they follow each other in
    time (as every recorder writes them), else None."""
    chunks = sorted(summary.chunk_indexes, key=attrgetter('chunk_start_offset'))
    if any(b.message_start_time < a.message_end_time for a, b in zip(chunks, chunks[1:])):
        return None
    return chunks


def _iter_indexed(stream, reader, summary, topics, chunk_range=None):
    """Yield (schema, channel, message) of a file with chunk indexes in log-time order.

    mcap's iter_messages orders messages through a heap of Python objects: 20 to 30 us of CPU
    a frame of three token messages, 5 % of reading it (benchmarks/bench_score.py
    --read-split). Chunks that follow each other in time in file order, as every recorder
    writes them, are read one by one with mcap's chunk API instead and sorted by log time
    inside each (a stable sort): the same order, log time first, then file position. Other
    files go through iter_messages. chunk_range (a slice of the chunks in file order, for
    time-ordered chunks only) reads a part of the file (bag_parts).
    """
    chunks = ordered_chunks(summary)
    if chunks is None:
        if chunk_range is not None:
            raise ValueError('chunk ranges need chunks in time order')
        yield from reader.iter_messages(topics=topics, log_time_order=True)
        return
    if chunk_range is not None:
        chunks = chunks[chunk_range]
    # channel id -> wanted; a message of a channel the summary lacks is a KeyError, as in mcap
    keep = {cid: topics is None or channel.topic in topics
            for cid, channel in summary.channels.items()}
    size = stream.seek(0, os.SEEK_END)
    for index in chunks:
        if index.message_index_offsets and not any(map(keep.__getitem__,
                                                       index.message_index_offsets)):
            continue  # the chunk's message indexes say it holds none of the topics
        name = getattr(stream, 'name', 'MCAP file')
        if (index.chunk_length > MAX_RECORD_BYTES
                or index.chunk_start_offset + index.chunk_length > size):
            raise BagError(f'{name}: a chunk index declares {index.chunk_length} bytes at offset '
                           f'{index.chunk_start_offset}, over the {MAX_RECORD_BYTES} byte limit '
                           f'or past the end of the {size} byte file (not read)')
        check_chunk_size(index.uncompressed_size, name)
        stream.seek(index.chunk_start_offset + 1 + 8)  # past the opcode and record length
        records = breakup_chunk(Chunk.read(ReadDataStream(stream)), validate_crc=True)
        messages = [r for r in records if isinstance(r, Message) and keep[r.channel_id]]
        messages.sort(key=attrgetter('log_time'))
        for message in messages:
            channel = summary.channels[message.channel_id]
            yield summary.schemas.get(channel.schema_id), channel, message


def _iter_file(path, topics, allow_truncated, report, chunk_range=None):
    with open(path, 'rb') as stream:
        complete = _has_footer(stream, path)
        try:
            if complete:
                reader = open_reader(stream, validate_crcs=True)
                summary = reader.get_summary()
                if summary is not None and summary.chunk_indexes:
                    yield from _iter_indexed(stream, reader, summary, topics, chunk_range)
                    return
            if chunk_range is not None:
                raise ValueError(f'{path}: chunk ranges need an indexed MCAP file')
            size = stream.seek(0, os.SEEK_END)
            stream.seek(0)
            yield from _iter_linear(stream, topics)
        except BagError:
            raise
        except Exception as exc:  # mcap / zstd / struct raise many types on corrupt input
            if complete or stream.tell() < size:
                raise _corrupt(path, exc) from exc
            error = (f'{path}: file is truncated (no MCAP footer: writer killed?) after '
                     f'{report.messages} readable messages '
                     f'({type(exc).__name__}: {_one_line(exc)})')
            if not allow_truncated:
                raise BagError(f'{error}; --allow-truncated (allow_truncated=True) reads '
                               'them') from exc
            report.truncated, report.truncation_error = True, error


def _iter_records(path, topics, allow_truncated, report, chunk_range=None):
    """Yield (mcap path, schema, channel, message) of every MCAP file of a bag.

    chunk_range: only those chunks of a bag of one indexed MCAP file (bag_parts).
    """
    topics = None if topics is None else ([topics] if isinstance(topics, str) else list(topics))
    mcap_paths = _resolve(path)[1]
    if chunk_range is not None and len(mcap_paths) != 1:
        raise ValueError(f'{path}: chunk ranges need a bag of one MCAP file')
    for mcap_path in mcap_paths:
        for schema, channel, message in _iter_file(mcap_path, topics, allow_truncated, report,
                                                   chunk_range):
            report.messages += 1
            yield mcap_path, schema, channel, message


def _iter_messages(path, topics, allow_truncated, report, chunk_range=None):
    """Yield (mcap path, (topic, msg_type, log time, decoded)) of a bag."""
    factory, decoders = DecoderFactory(), {}
    for mcap_path, schema, channel, message in _iter_records(path, topics, allow_truncated,
                                                             report, chunk_range):
        key = (mcap_path, channel.id)
        if key not in decoders:
            try:
                # The schema parser prints its complaint to stderr before it raises: the
                # exception's text is what goes into the one line.
                with contextlib.redirect_stderr(io.StringIO()):
                    decoders[key] = factory.decoder_for(channel.message_encoding, schema)
            except Exception as exc:  # mcap_ros2's schema parser raises many types
                raise BagError(f'{mcap_path}: topic {channel.topic}: its schema '
                               f'{getattr(schema, "name", "?")!r} does not parse '
                               f'({type(exc).__name__}: {_one_line(exc)})') from exc
            if decoders[key] is None:
                raise BagError(f'{mcap_path}: topic {channel.topic} is not CDR with a ros2msg '
                               'schema')
        try:
            decoded = decoders[key](message.data)
        except Exception as exc:  # the CDR decoder raises many types on bad bytes
            raise BagError(f'{mcap_path}: topic {channel.topic}: message at log time '
                           f'{message.log_time} does not decode as {schema.name} '
                           f'({type(exc).__name__}: {_one_line(exc)})') from exc
        yield mcap_path, (channel.topic, schema.name, message.log_time, decoded)


def iter_messages(path, topics=None, *, allow_truncated=False, report=None):
    """Yield (topic, msg_type, log_time_ns, decoded_msg) of a bag dir or a .mcap file."""
    report = ReadReport() if report is None else report
    for _, item in _iter_messages(path, topics, allow_truncated, report):
        yield item


@dataclass
class RawMessage:
    """One recorded message as stored: CDR bytes with its channel's type and QoS."""

    topic: str
    msg_type: str
    log_time_ns: int
    publish_time_ns: int
    data: bytes
    qos_yaml: str  # the channel's offered_qos_profiles, as rosbag2 stores them


def iter_raw(path, topics=None, *, allow_truncated=False, report=None):
    """Yield RawMessage records (serialized, not decoded) of a bag, for replay."""
    report = ReadReport() if report is None else report
    for _, schema, channel, message in _iter_records(path, topics, allow_truncated, report):
        yield RawMessage(channel.topic, schema.name if schema else '', message.log_time,
                         message.publish_time, message.data,
                         channel.metadata.get('offered_qos_profiles', ''))


def group_frames(path, messages, topics, require, report, leftovers=None):
    """Yield a Frame per header stamp from (mcap path, topic, Image message) tuples.

    A frame is emitted as soon as all `require` topics of its stamp have arrived (a topic met
    twice before keeps its later message); frames still incomplete at the end are counted in
    the report. With a `leftovers` list (reading a part of a bag, bag_parts), they are appended
    to it instead, as (stamp, [(topic, array, frames emitted before it, message number)]).
    """
    topics = [topics] if isinstance(topics, str) else list(topics)
    require = set(topics if require is None else require)
    if not require <= set(topics):
        raise ValueError(f'require {sorted(require - set(topics))} not in topics {topics}')
    pending: dict[int, dict[str, np.ndarray]] = {}
    emitted: dict[int, None] = {}  # recently completed stamps, to drop late optional topics
    history: dict[int, list] = {}  # with leftovers: the pending stamps' messages in order
    count = 0  # frames emitted by this call
    for number, (mcap_path, topic, msg) in enumerate(messages):
        try:
            stamp = tokens.stamp_to_ns(msg.header.stamp)
            array = tokens.image_to_array(msg, topic)
        except tokens.TokenContractError as exc:
            raise BagError(f'{mcap_path}: {exc}') from exc
        except (AttributeError, TypeError) as exc:  # a schema that parsed into another layout
            raise BagError(f'{mcap_path}: topic {topic}: message {number} does not have the '
                           f'{IMAGE_TYPE} layout ({type(exc).__name__}: '
                           f'{_one_line(exc)})') from exc
        if stamp in emitted:
            continue
        frame = pending.setdefault(stamp, {})
        frame[topic] = array
        if leftovers is not None:
            history.setdefault(stamp, []).append((topic, array, count, number))
        if require <= frame.keys():
            del pending[stamp]
            history.pop(stamp, None)
            emitted[stamp] = None
            if len(emitted) > MAX_PENDING_STAMPS:
                del emitted[next(iter(emitted))]
            report.frames += 1
            count += 1
            yield Frame(stamp, frame)
        elif len(pending) > MAX_PENDING_STAMPS:
            raise BagError(f'{path}: over {MAX_PENDING_STAMPS} stamps still wait for one of '
                           f'{sorted(require)}: not a token bag with all of them (pass '
                           'require= with the topics it has)')
    if leftovers is not None:
        leftovers.extend(history.items())
        return
    count_incomplete(report, pending.values(), require)


def count_incomplete(report, frames, require):
    """Count frames (dicts topic -> array) that lack some of `require` in the report."""
    for frame in frames:
        report.incomplete_frames += 1
        for topic in require - frame.keys():
            report.missing[topic] = report.missing.get(topic, 0) + 1


def iter_frames(path, topics=TOKEN_TOPICS, require=None, *, allow_truncated=False,
                report: ReadReport | None = None, chunk_range=None, leftovers=None):
    """Yield a Frame per header stamp as soon as all required Image topics have arrived.

    chunk_range and leftovers read a part of a bag (bag_parts): see group_frames.
    """
    report = ReadReport() if report is None else report
    topics = [topics] if isinstance(topics, str) else list(topics)

    def images():
        for mcap_path, (topic, msg_type, _, msg) in _iter_messages(
                path, topics, allow_truncated, report, chunk_range):
            if msg_type != IMAGE_TYPE:
                raise BagError(f'{mcap_path}: topic {topic} is {msg_type}; frames are '
                               f'{IMAGE_TYPE} only')
            yield mcap_path, topic, msg
    yield from group_frames(path, images(), topics, require, report, leftovers)
