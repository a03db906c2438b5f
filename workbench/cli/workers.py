"""``--workers`` and ``--ray``: where a command's independent jobs run."""

from __future__ import annotations

import argparse
from collections.abc import Iterator
from contextlib import contextmanager


def add_worker_arguments(p: argparse.ArgumentParser, default: str) -> None:
    """The executor options; ``default`` says what a left-out ``--workers`` means."""
    p.add_argument(
        "--workers", type=int, default=None, help=f"local worker processes (default: {default})"
    )
    p.add_argument(
        "--ray",
        nargs="?",
        const="",
        default=None,
        metavar="ADDRESS",
        help="run on a Ray cluster at ADDRESS (host:port), or on a local Ray instance without "
        'one; needs pip install -e ".[cluster]"',
    )


def executor_name(args: argparse.Namespace) -> str:
    """How a report names where the jobs ran."""
    if args.ray is not None:
        return f"Ray ({args.ray or 'local instance'})"
    return "a local process pool"


def collection_executor(args: argparse.Namespace, chunks: int):
    """The executor of a collection's ``chunks`` chunks, or None to run them in this process
    (one worker, or too little work to be worth starting others).

    Raises:
        ConfigError: ``--workers`` is not in [1, 256].
    """
    from pvp.executor import LocalPool, RayCluster, check_workers, default_workers

    workers = check_workers(default_workers(1) if args.workers is None else args.workers)
    if args.ray is not None:
        return RayCluster(args.ray or None, workers)
    if workers == 1 or chunks <= 1:
        return None
    return LocalPool(min(workers, chunks))


@contextmanager
def running(executor) -> Iterator:
    """Yield ``executor`` (or None); on the way out close it, or end its workers at once if
    the body failed or was interrupted."""
    try:
        yield executor
    except BaseException:
        if executor is not None:
            executor.abort()
        raise
    if executor is not None:
        executor.close()
