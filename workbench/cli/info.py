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

    print(f"{args.file}")
    print(format_summary(summarize(args.file, verify=True)))  # every byte read: damage shows
    return 0
