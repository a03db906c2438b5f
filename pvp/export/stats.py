"""Feature statistics as LeRobot stores them (``meta/stats.json`` and each episode's row).

Each feature gets ``min``, ``max``, ``mean``, ``std``, ``count`` and the quantiles ``q01``,
``q10``, ``q50``, ``q90``, ``q99``, per dimension. Vectors are computed exactly from every
frame. Camera frames are per colour channel, in [0, 1], shaped (3, 1, 1) as LeRobot keeps
them; they come from a 256-bin histogram of the uint8 pixels, which is exact for 8-bit data
and lets the whole dataset be summed one episode at a time.
"""

from __future__ import annotations

from typing import Any

import numpy as np

QUANTILES = {"q01": 0.01, "q10": 0.10, "q50": 0.50, "q90": 0.90, "q99": 0.99}
_LEVELS = 256


def vector_stats(values: np.ndarray) -> dict[str, Any]:
    """Statistics of (F, D) values over the F frames, as JSON-ready lists."""
    values = np.asarray(values, dtype=np.float64)
    out: dict[str, Any] = {
        "min": values.min(axis=0).tolist(),
        "max": values.max(axis=0).tolist(),
        "mean": values.mean(axis=0).tolist(),
        "std": values.std(axis=0).tolist(),
        "count": [int(values.shape[0])],
    }
    quantiles = np.quantile(values, list(QUANTILES.values()), axis=0)  # one sort for all five
    for key, row in zip(QUANTILES, quantiles, strict=True):
        out[key] = row.tolist()
    return out


def pixel_histogram(frames: np.ndarray) -> np.ndarray:
    """(3, 256) counts of each uint8 level per channel of (F, H, W, 3) frames."""
    channels = frames.reshape(-1, frames.shape[-1])
    return np.stack([np.bincount(channels[:, c], minlength=_LEVELS) for c in range(3)])


def image_stats(histogram: np.ndarray, frames: int) -> dict[str, Any]:
    """Per-channel statistics in [0, 1] from a :func:`pixel_histogram` (summed over ``frames``
    frames), each shaped (3, 1, 1)."""
    levels = np.arange(_LEVELS) / (_LEVELS - 1.0)
    totals = histogram.sum(axis=1).astype(np.float64)
    mean = (histogram * levels).sum(axis=1) / totals
    var = (histogram * levels**2).sum(axis=1) / totals - mean**2
    cdf = np.cumsum(histogram, axis=1) / totals[:, None]
    present = histogram > 0

    def per_channel(values) -> list:
        return [[[float(v)]] for v in values]

    out: dict[str, Any] = {
        "min": per_channel(levels[present.argmax(axis=1)]),
        "max": per_channel(levels[_LEVELS - 1 - present[:, ::-1].argmax(axis=1)]),
        "mean": per_channel(mean),
        "std": per_channel(np.sqrt(np.maximum(var, 0.0))),
        "count": [int(frames)],
    }
    for key, q in QUANTILES.items():
        # the lowest level whose cumulative share reaches q (the "inverted cdf" quantile)
        out[key] = per_channel(levels[(cdf >= q - 1e-12).argmax(axis=1)])
    return out
