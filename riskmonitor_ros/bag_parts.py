"""Read one bag in parts, one per process, and put its frames back as one reading gives them.

A part is a contiguous range of the chunks of a bag's MCAP file (bag.iter_frames with
chunk_range). A frame whose messages fall into two parts (a chunk ends after its plan token,
say) is left over by each part, with where it stood among the part's frames; stitch() joins
those halves in message order, as bag.group_frames would have met them, and says where each
joined frame goes. What stitch cannot reproduce exactly it refuses (returns None), and the
caller reads the bag in one piece: a stamp that one part completes on its own while another
part holds messages of it too (a topic recorded twice for one stamp across a chunk edge).
"""
from dataclasses import dataclass, field
import os

import numpy as np

from riskmonitor_ros import bag

MIN_CHUNKS_PER_PART = 2


def chunk_ranges(path, parts):
    """Return `parts` slices of the chunks of a bag's one MCAP file, in file order and about
    equal in bytes, or None when the bag cannot be read in parts (several files, no footer or
    chunk index, chunks out of time order, fewer than MIN_CHUNKS_PER_PART chunks a part)."""
    if parts < 2:
        return None
    try:
        mcap_paths = bag.read_info(path).mcap_paths
        if len(mcap_paths) != 1:
            return None
        with open(mcap_paths[0], 'rb') as stream:
            size = stream.seek(0, os.SEEK_END)
            stream.seek(0)
            summary = bag.open_reader(stream).get_summary() if size else None
    except Exception:  # a bag that cannot be read so is read in one piece, which says why
        return None
    chunks = bag.ordered_chunks(summary) if summary is not None else None
    if not chunks or len(chunks) < parts * MIN_CHUNKS_PER_PART:
        return None
    ends = np.cumsum([c.chunk_length for c in chunks])
    cuts = [0, *np.searchsorted(ends, ends[-1] * np.arange(1, parts) / parts, side='right'),
            len(chunks)]
    return [slice(int(a), int(b)) for a, b in zip(cuts, cuts[1:])]


@dataclass
class Part:
    """What one part's reading gave: its frames' stamps in order and its left-over messages."""

    stamps: np.ndarray  # (F,) int64, the frames the part completed, in its order
    leftovers: list  # group_frames' (stamp, [(topic, array, frames before, message number)])


@dataclass
class Stitched:
    """The joined frames: per part, (position among its frames, bag.Frame), in order."""

    inserts: list  # one list per part
    incomplete: list = field(default_factory=list)  # topic -> array dicts never completed


def stitch(parts, require):
    """Join the left-over halves of frames across parts; return Stitched, or None (see above).

    A frame joined within part j goes before the part's frame at the position its completing
    message had; messages of a stamp already complete are dropped, as group_frames drops them.
    """
    require = set(require)
    carried: dict[int, dict] = {}  # stamps still incomplete after the parts so far
    done: set[int] = set()  # stamps completed by the parts so far
    inserts = []
    for part in parts:
        own = set(part.stamps.tolist())
        if own & (carried.keys() | done):
            return None  # a stamp this part completed had messages before it
        joined, still = [], {}
        for stamp, messages in part.leftovers:
            if stamp in done:
                continue
            frame = dict(carried.pop(stamp, {}))
            for topic, array, position, number in messages:
                frame[topic] = array
                if require <= frame.keys():
                    joined.append((position, number, bag.Frame(stamp, frame)))
                    done.add(stamp)
                    break
            else:
                still[stamp] = frame
        carried.update(still)
        done |= own
        joined.sort(key=lambda item: item[:2])
        inserts.append([(position, frame) for position, _, frame in joined])
    return Stitched(inserts, list(carried.values()))
