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


class StepTimer(Timer):
    """A :class:`Timer` for ``mj_step`` that also counts the physics steps its calls ran."""

    def __init__(self, fn):
        super().__init__(fn)
        self.steps = 0

    def __call__(self, model, data, nstep=1):
        self.steps += nstep
        return super().__call__(model, data, nstep)
