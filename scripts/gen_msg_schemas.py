#!/usr/bin/env python3
"""Regenerate riskmonitor_ros/msg_schemas/ from the .msg files of a ROS 2 install.

The texts are built the way rosbag2's LocalMessageDefinitionSource (rosbag2_cpp) builds the MCAP
schema of a topic: the .msg file verbatim, then every dependency, depth first in sorted order,
each after a line of 80 '=' and 'MSG: <pkg>/<Type>'. The RIHS01 type hashes are read from the
type-description .json files next to the .msg files and printed for riskmonitor_ros.bag.

Usage: scripts/gen_msg_schemas.py [--share DIR ...] [--check]
"""
import argparse
import json
import os
from pathlib import Path
import re
import sys

ROOT = Path(__file__).resolve().parent.parent
OUT_DIR = ROOT / 'riskmonitor_ros' / 'msg_schemas'
TYPES = (
    'sensor_msgs/msg/Image',
    'std_msgs/msg/Float32',
    'std_msgs/msg/Bool',
    'diagnostic_msgs/msg/DiagnosticArray',
    'visualization_msgs/msg/MarkerArray',  # score --bag-out --scene: the scene for Foxglove
)
# Same expressions as rosbag2_cpp local_message_definition_source.cpp.
FIELD_TYPE_RE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')
PRIMITIVES = frozenset((
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16', 'int32',
    'uint32', 'int64', 'uint64', 'string'))
DELIMITER = '=' * 80 + '\n'


def share_dirs(extra):
    """Return the share/ directories to search, explicit ones first."""
    dirs = [Path(d) for d in extra]
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        if prefix:
            dirs.append(Path(prefix) / 'share')
    dirs += [ROOT / '.venv' / 'share', Path(sys.prefix) / 'share']
    return dirs


def find_file(dirs, msg_type, suffix):
    """Return the path of <pkg>/msg/<Type><suffix> for 'pkg/Type' or 'pkg/msg/Type'."""
    parts = msg_type.split('/')
    pkg, name = parts[0], parts[-1]
    for share in dirs:
        path = share / pkg / 'msg' / (name + suffix)
        if path.is_file():
            return path
    raise SystemExit(f'{msg_type}: no {pkg}/msg/{name}{suffix} under {", ".join(map(str, dirs))}')


def dependencies(text, package):
    """Return the sorted non-primitive field types of a .msg text, package-qualified."""
    deps = set()
    for match in FIELD_TYPE_RE.finditer(text):
        name = match.group(1)
        if name in PRIMITIVES:
            continue
        deps.add(name if '/' in name else f'{package}/{name}')
    return sorted(deps)


def full_text(dirs, root_type):
    """Return the concatenated definition of root_type as rosbag2 writes it into MCAP."""
    seen = set()

    def append(msg_type, depth):
        if depth <= 0:
            raise SystemExit(f'{root_type}: dependency recursion too deep')
        text = find_file(dirs, msg_type, '.msg').read_bytes().decode('utf-8')
        result = text
        for dep in dependencies(text, msg_type.split('/')[0]):
            if dep not in seen:
                seen.add(dep)
                result += '\n' + DELIMITER + 'MSG: ' + dep + '\n' + append(dep, depth - 1)
        return result

    return append(root_type, 50)


def type_hash(dirs, msg_type):
    """Return the RIHS01 hash of msg_type from its type-description .json file."""
    doc = json.loads(find_file(dirs, msg_type, '.json').read_text())
    for entry in doc['type_hashes']:
        if entry['type_name'] == msg_type:
            return entry['hash_string']
    raise SystemExit(f'{msg_type}: no hash for it in its .json file')


def main(argv=None):
    """Write (or with --check, compare) the schema files and print the type hashes."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--share', action='append', default=[], help='a ROS share/ directory')
    parser.add_argument('--check', action='store_true', help='fail if any file is out of date')
    args = parser.parse_args(argv)
    dirs = share_dirs(args.share)
    stale = []
    OUT_DIR.mkdir(parents=True, exist_ok=True)
    for msg_type in TYPES:
        path = OUT_DIR / (msg_type.replace('/', '__') + '.msg')
        text = full_text(dirs, msg_type)
        if args.check:
            if not path.is_file() or path.read_bytes() != text.encode('utf-8'):
                stale.append(str(path))
        else:
            path.write_bytes(text.encode('utf-8'))
        print(f'    {msg_type!r}: {type_hash(dirs, msg_type)!r},')
    if stale:
        raise SystemExit('out of date: ' + ', '.join(stale))


if __name__ == '__main__':
    main()
