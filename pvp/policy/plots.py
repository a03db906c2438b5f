"""The training loss curve as a PNG (matplotlib, no display needed)."""

from __future__ import annotations

from pathlib import Path

from pvp.atomic import write_atomic
from pvp.policy.checkpoint import CheckpointMeta
from pvp.policy.config import loss_name

LOSS_AXIS = {
    "NLL": "negative log-likelihood per sample",
    "flow loss": "squared velocity error per sample",
}


def write_loss_curve(meta: CheckpointMeta, path: Path) -> None:
    """Training and validation loss against the step, written to ``path``.

    Raises:
        OutputError: ``path`` cannot be written.
    """
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.0), dpi=100)
    try:
        if meta.train_loss:
            steps, values = zip(*meta.train_loss, strict=True)
            ax.plot(steps, values, label="training")
        if meta.val_loss:
            steps, values = zip(*meta.val_loss, strict=True)
            ax.plot(steps, values, label="validation (held-out demos)")
        ax.set_xlabel("step")
        ax.set_ylabel(LOSS_AXIS[loss_name(meta.spec.network.head)])
        spec = meta.spec
        ax.set_title(f"{spec.preset} preset, {spec.network.head}, {spec.demos} demos")
        ax.grid(alpha=0.3)
        ax.legend()
        fig.tight_layout()
        # A full disk fails here in one line: the checkpoint before it is whole.
        write_atomic(path, fig.savefig, suffix=".tmp.png")
    finally:
        plt.close(fig)
