"""Wall-time measurement of the evaluation's per-frame costs."""
import time

import numpy as np


def median_ms(fn, repeats=50):
    """Return the median wall time of fn() in ms, after one warm-up call."""
    fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append((time.perf_counter() - start) * 1e3)
    return float(np.median(times))
