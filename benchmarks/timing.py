"""What the benchmark scripts share: a wrapper that times every call of a function."""

from __future__ import annotations

import time


class Timer:
    """Accumulates the time spent inside a wrapped function."""

    def __init__(self, fn):
        self.fn, self.seconds, self.calls = fn, 0.0, 0

    def __call__(self, *a, **k):
        t = time.perf_counter()
        try:
            return self.fn(*a, **k)
        finally:
            self.seconds += time.perf_counter() - t
            self.calls += 1
