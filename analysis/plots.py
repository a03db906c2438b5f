"""The studies' charts as PNG bytes (matplotlib's Agg backend: no display needed)."""

from __future__ import annotations

import contextlib
import io
from collections.abc import Iterator, Sequence

from .stats import Cell

COLOURS = ("#1f6fb4", "#d9661f", "#3a8f3a", "#9b4f96")


@contextlib.contextmanager
def _figure(width: float = 6.4, height: float = 4.2) -> Iterator:
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    fig, ax = plt.subplots(figsize=(width, height), dpi=100)
    try:
        yield fig, ax
    finally:
        plt.close(fig)


def _png(fig) -> bytes:
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png")
    return buffer.getvalue()


def success_vs_size(cells: Sequence[Cell], arms: Sequence[str], title: str) -> bytes:
    """Mean success rate against training demos per arm, one standard deviation shaded."""
    with _figure() as (fig, ax):
        for colour, arm in zip(COLOURS, arms, strict=False):
            mine = sorted((c for c in cells if c.arm == arm), key=lambda c: c.demos)
            sizes = [c.demos for c in mine]
            mean = [100 * c.mean for c in mine]
            std = [100 * c.std for c in mine]
            ax.plot(sizes, mean, marker="o", color=colour, label=arm)
            low = [max(m - s, 0.0) for m, s in zip(mean, std, strict=True)]
            high = [min(m + s, 100.0) for m, s in zip(mean, std, strict=True)]
            ax.fill_between(sizes, low, high, color=colour, alpha=0.2)
        ax.set_xlabel("training demos")
        ax.set_ylabel("success rate (%)")
        ax.set_ylim(-2, 102)
        ax.set_xticks(sorted({c.demos for c in cells}))
        ax.set_title(title)
        ax.grid(alpha=0.3)
        ax.legend()
        return _png(fig)


def length_histograms(lengths: dict[str, Sequence[int]], title: str) -> bytes:
    """Histograms of demo lengths (policy steps at 5 Hz), one per dataset."""
    with _figure() as (fig, ax):
        every = [n for values in lengths.values() for n in values]
        lo, hi = (min(every), max(every)) if every else (0, 1)
        bins = range(lo, hi + 2)
        for colour, (label, values) in zip(COLOURS, lengths.items(), strict=False):
            ax.hist(list(values), bins=bins, alpha=0.55, color=colour, label=label)
        ax.set_xlabel("demo length (steps at 5 Hz)")
        ax.set_ylabel("demos")
        ax.set_title(title)
        ax.grid(alpha=0.3)
        ax.legend()
        return _png(fig)


def success_bars(cells: Sequence[Cell], title: str) -> bytes:
    """Mean success rate per arm with one standard deviation as error bars."""
    with _figure() as (fig, ax):
        labels = [c.arm for c in cells]
        ax.bar(
            range(len(cells)),
            [100 * c.mean for c in cells],
            yerr=[100 * c.std for c in cells],
            capsize=6,
            color=[COLOURS[i % len(COLOURS)] for i in range(len(cells))],
        )
        ax.set_xticks(range(len(cells)), labels)
        ax.set_ylabel("success rate (%)")
        ax.set_ylim(0, 105)
        ax.set_title(title)
        ax.grid(alpha=0.3, axis="y")
        return _png(fig)


def interventions_bars(names: Sequence[str], failures: Sequence[int], title: str) -> bytes:
    """Interventions per collection variant (the robustness ablation)."""
    with _figure() as (fig, ax):
        bars = ax.bar(range(len(names)), failures, color=COLOURS[: len(names)])
        ax.bar_label(bars, labels=[str(f) for f in failures])
        ax.set_xticks(range(len(names)), list(names))
        ax.set_ylabel("interventions")
        ax.set_ylim(0, max([*failures, 0]) + 1)
        ax.set_title(title)
        ax.grid(alpha=0.3, axis="y")
        return _png(fig)
