"""The allocator setting of the processes that run the model: batch scoring and the node."""
import ctypes
import ctypes.util

_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3


def keep_freed_memory() -> bool:
    """Keep freed memory in the process for reuse instead of returning it to the OS (glibc).

    By default glibc maps blocks of a few MB on their own and unmaps them when freed, and trims
    the heap, so every batch's tensors page-fault their memory back in, thousands of faults a
    batch and a large share of the model's CPU time (docs/performance.md). Afterwards blocks up
    to 32 MiB (glibc's maximum) come from the heap, which is not trimmed: memory stays at its
    high-water mark, the right trade for a batch job. Returns whether it took effect (False without
    glibc).
    """
    try:
        mallopt = ctypes.CDLL(ctypes.util.find_library('c')).mallopt
    except (OSError, AttributeError):
        return False
    return bool(mallopt(_M_TRIM_THRESHOLD, 1 << 30) and mallopt(_M_MMAP_THRESHOLD, 32 << 20))
