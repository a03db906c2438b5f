"""``pvp-workbench info``: summarise any dataset file."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``info`` sub-command."""
    p = sub.add_parser(
        "info",
        help=(
            "summarise a dataset: episodes (placed, unplaced), source, length mean/std of "
            "placed demos, interventions"
        ),
        description="Print what a pvp-workbench HDF5 dataset holds.",
    )
    p.add_argument("file", type=Path, help="the .hdf5 dataset")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Print the summary."""
    from pvp.dataset import format_summary, summarize

    summary = summarize(args.file, verify=True)  # every byte read: damage shows
    print(f"{args.file}")  # only once it is known to be a dataset: an error stays one line
    print(format_summary(summary))
    return 0
