"""Where independent jobs run (collection chunks, a study's runs): a process pool or Ray.

Both run one job per call of a module-level function and hand each result back to the
parent as it finishes; the parent orders them. Every job carries its own seeds, so what it
returns does not depend on the executor, the number of workers or the order of completion.

The pool uses the ``spawn`` start method: MuJoCo's EGL contexts and torch's thread pools do
not survive ``fork``. Ray is an optional extra (``pip install -e ".[cluster]"``) imported only
when asked for; a cluster address is probed over TCP first, so an address where nothing
answers fails in seconds instead of waiting on Ray's own reconnect loop.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import signal
import socket
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any, Protocol, TypeVar

from pvp.errors import ConfigError, PvpError

log = logging.getLogger(__name__)

PROBE_SECONDS = 3.0  # how long a cluster address may take to accept a TCP connection
DEFAULT_RAY_PORT = 6379


class Closable(Protocol):
    def close(self) -> None: ...


Built = TypeVar("Built", bound=Closable)


class WorkerCache:
    """What a worker process builds once and reuses for job after job (a scene costs
    seconds): at most ``size`` objects, the oldest closed and dropped to make room."""

    def __init__(self, size: int) -> None:
        if size < 1:
            raise ConfigError(f"a worker cache holds at least one object, got size {size}")
        self.size = size
        self._held: dict[str, Closable] = {}

    def get(self, key: str, build: Callable[[], Built]) -> Built:
        """The object cached under ``key``, built by ``build()`` if there is none."""
        if key not in self._held:
            while len(self._held) >= self.size:
                self._held.pop(next(iter(self._held))).close()
            self._held[key] = build()
        return self._held[key]  # type: ignore[return-value]

    def __len__(self) -> int:
        return len(self._held)


class ClusterError(PvpError, ConnectionError):
    """No Ray cluster answers at the given address, or Ray is not installed."""


class WorkerError(PvpError, RuntimeError):
    """A worker process died while running a job (killed, or out of memory)."""


WORKER_DIED = (
    "a worker process died while running a job (killed, or out of memory?); what finished "
    "is kept, repeat the command to continue"
)


class Executor(Protocol):
    """Runs independent jobs and yields ``(index, result)`` as each finishes."""

    workers: int

    def run(self, fn: Callable[[Any], Any], jobs: Sequence[Any]) -> Iterator[tuple[int, Any]]:
        """Run ``fn(job)`` for every job; exceptions of a job propagate from the iterator."""

    def close(self) -> None:
        """Stop the workers once their jobs are done."""

    def abort(self) -> None:
        """Stop the workers now (Ctrl-C); a job cut short leaves only what it had written
        durably (checkpoints and dataset episodes are written whole or not at all)."""


class InOrder:
    """Hands results on in job order as they arrive in any order."""

    def __init__(self) -> None:
        self._waiting: dict[int, Any] = {}
        self.next = 0

    def push(self, index: int, result: Any) -> list[Any]:
        """Take job ``index``'s result; return every result now due, in order."""
        self._waiting[index] = result
        due = []
        while self.next in self._waiting:
            due.append(self._waiting.pop(self.next))
            self.next += 1
        return due


def in_order(completed: Iterator[tuple[int, Any]]) -> Iterator[Any]:
    """The results of :meth:`Executor.run` in job order (each as soon as it is due)."""
    order = InOrder()
    for index, result in completed:
        yield from order.push(index, result)


PARENT_POLL_SECONDS = 0.5  # how often a worker looks whether its parent is still there


def _watch_parent(parent: int) -> None:
    """End this worker once its parent has gone (it is then adopted by another process)."""
    while os.getppid() == parent:
        time.sleep(PARENT_POLL_SECONDS)
    os._exit(1)


def _start_worker(output: str | None, parent: int) -> None:
    # Ctrl-C reaches the whole process group: the parent alone handles it and ends the workers.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # A parent killed (SIGKILL, SIGTERM) never ends its workers: they would go on with their
    # job, or wait for the next for ever, and hold a `| tee` open. Linux's PR_SET_PDEATHSIG
    # fires when the parent's *thread* that started the worker ends, and a job thread of the
    # terminal app may end while its pool lives on, so each worker watches its parent.
    threading.Thread(target=_watch_parent, args=(parent,), name="parent-watch", daemon=True).start()
    if output is not None:
        fd = os.open(output, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
        os.dup2(fd, 1)
        os.dup2(fd, 2)
        os.close(fd)


def check_workers(workers: int) -> int:
    """Validate a worker count (an integer in [1, 256])."""
    if isinstance(workers, bool) or not isinstance(workers, int) or not 1 <= workers <= 256:
        raise ConfigError(f"--workers must be an integer in [1, 256], got {workers!r}")
    return workers


class LocalPool:
    """``workers`` spawned processes on this machine.

    Args:
        workers: Processes (each job uses the threads its own settings fix).
        output: A file the workers' stdout and stderr append to (None: the parent's), for a
            parent whose terminal is a full-screen app.
    """

    def __init__(self, workers: int, output: str | None = None) -> None:
        self.workers = check_workers(workers)
        self._pool = ProcessPoolExecutor(
            workers,
            mp_context=multiprocessing.get_context("spawn"),
            initializer=_start_worker,
            initargs=(output, os.getpid()),
        )

    def run(self, fn: Callable[[Any], Any], jobs: Sequence[Any]) -> Iterator[tuple[int, Any]]:
        """Run ``fn(job)`` for every job, yielding ``(index, result)`` as each finishes.

        A job's error ends the jobs still running (cancelling the others would let them
        finish first, and a study's collection can take hours) before it propagates. A
        caller that stops reading early closes or aborts the pool, which drops the jobs not
        yet started.
        """
        # Jobs not yet started stay queued until close() or abort(), where the pool's own
        # thread cancels them: cancelling them from this thread races that thread's handling
        # of a worker abort() ended, which raises on Python 3.11.
        pending = {self._pool.submit(fn, job): i for i, job in enumerate(jobs)}
        while pending:
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for future in done:
                index = pending.pop(future)
                try:
                    result = future.result()
                except BrokenProcessPool:
                    raise WorkerError(WORKER_DIED) from None
                except BaseException:
                    self._end_running(pending)
                    raise
                yield index, result

    def _end_running(self, pending: dict) -> None:
        if any(future.running() for future in pending):
            log.info("a job failed: ending the jobs still running")
            self.abort()

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)

    def abort(self) -> None:
        # concurrent.futures has no public way to end busy workers before Python 3.14.
        processes = list((getattr(self._pool, "_processes", None) or {}).values())
        results = getattr(self._pool, "_result_queue", None)
        for process in processes:
            process.terminate()
        self._pool.shutdown(wait=False, cancel_futures=True)
        for process in processes:
            process.join(timeout=5)
        # A worker ended part-way through sending a result leaves the pool's manager thread
        # reading a message that never ends, and Python's exit waits for that thread. The
        # parent's own copy of the pipe's write end is the last one open: closing it ends
        # the read.
        if results is not None:
            results._writer.close()

    def __enter__(self) -> LocalPool:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _host_port(address: str) -> tuple[str, int]:
    bare = address.split("://", 1)[-1].rstrip("/")
    host, _, port = bare.rpartition(":")
    if not host:
        return bare, DEFAULT_RAY_PORT
    try:
        return host.strip("[]"), int(port)
    except ValueError:
        raise ConfigError(
            f"--ray {address}: the port must be a number, e.g. 10.0.0.5:6379"
        ) from None


def probe(address: str, seconds: float = PROBE_SECONDS) -> None:
    """Fail unless something accepts a TCP connection at ``address`` within ``seconds``.

    Raises:
        ClusterError: Nothing answers there.
    """
    host, port = _host_port(address)
    try:
        with socket.create_connection((host, port), timeout=seconds):
            return
    except OSError as exc:
        reason = "timed out" if isinstance(exc, TimeoutError) else (exc.strerror or str(exc))
        raise ClusterError(
            f"no Ray cluster answers at {address} ({reason}); start one with `ray start "
            "--head` there, or leave out the address for a local Ray instance"
        ) from None


class RayCluster:
    """Jobs as Ray remote functions, on a cluster at ``address`` or a local Ray instance.

    Args:
        address: ``host:port`` or ``ray://host:port`` of a running cluster; None starts a
            local instance with ``workers`` CPUs.
        workers: CPUs of the local instance (a cluster's size is its own).
        cpus_per_job: CPUs each job reserves (its torch threads).
    """

    def __init__(self, address: str | None, workers: int, cpus_per_job: int = 1) -> None:
        try:
            import ray
        except ImportError:
            raise ClusterError(
                'Ray is not installed; pip install -e ".[cluster]" (or leave out --ray)'
            ) from None
        if address is not None and address != "auto":
            probe(address)
        self._ray = ray
        self.cpus_per_job = cpus_per_job
        kwargs: dict[str, Any] = {"logging_level": logging.WARNING, "log_to_driver": False}
        if address is None:
            kwargs |= {"num_cpus": workers, "include_dashboard": False}
        try:
            context = ray.init(address=address, **kwargs)
        except (ConnectionError, RuntimeError, ValueError) as exc:
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise ClusterError(f"cannot join the Ray cluster at {address}: {first}") from None
        self._context = context
        self.workers = int(ray.cluster_resources().get("CPU", workers))

    def run(self, fn: Callable[[Any], Any], jobs: Sequence[Any]) -> Iterator[tuple[int, Any]]:
        ray = self._ray
        remote = ray.remote(num_cpus=self.cpus_per_job, max_retries=0)(fn)
        pending = {remote.remote(job): i for i, job in enumerate(jobs)}
        try:
            while pending:
                done, _ = ray.wait(list(pending), num_returns=1)
                for ref in done:
                    index = pending.pop(ref)
                    try:
                        result = ray.get(ref)
                    except ray.exceptions.RayTaskError as exc:
                        # The job's own error (a PvpError stays one line), not Ray's wrapper.
                        raise exc.cause from None
                    except ray.exceptions.RayError:
                        raise WorkerError(WORKER_DIED) from None
                    yield index, result
        finally:
            for ref in pending:
                ray.cancel(ref, force=True)

    def close(self) -> None:
        self._ray.shutdown()

    def abort(self) -> None:
        self._ray.shutdown()  # pending jobs were cancelled when the iterator closed

    def __enter__(self) -> RayCluster:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def default_workers(threads_per_job: int) -> int:
    """One worker per group of cores a job's torch threads use (at least one)."""
    return max(1, (os.cpu_count() or 1) // threads_per_job)


def make_executor(workers: int, ray_address: str | None, use_ray: bool, cpus_per_job: int = 1):
    """The pool, or Ray when ``use_ray`` (``ray_address`` None: a local instance)."""
    if use_ray:
        return RayCluster(ray_address, workers, cpus_per_job)
    return LocalPool(workers)
