"""The local pool runs every job in spawned workers; a dead cluster address fails at once."""

from __future__ import annotations

import os
import signal
import socket
import struct
import subprocess
import sys
import time
from pathlib import Path

import pytest

from pvp.errors import ConfigError, DatasetError
from pvp.executor import ClusterError, LocalPool, WorkerCache, WorkerError, probe


def square(x: int) -> int:
    return x * x


def fail_on_three(x: int) -> int:
    if x == 3:
        raise DatasetError("three is not a dataset")
    return x


def test_pool_yields_every_result_with_its_index():
    with LocalPool(2) as pool:
        got = dict(pool.run(square, [3, 1, 4, 1, 5]))
    assert got == {0: 9, 1: 1, 2: 16, 3: 1, 4: 25}


def test_a_jobs_own_error_reaches_the_parent_unchanged():
    with LocalPool(1) as pool, pytest.raises(DatasetError, match="three is not a dataset"):
        list(pool.run(fail_on_three, [1, 3]))


def shout(x: int) -> int:
    print(f"stdout {x}", flush=True)
    os.write(2, f"stderr {x}\n".encode())
    return x


def test_workers_print_into_the_output_file(tmp_path):
    out = tmp_path / "workers.log"
    with LocalPool(1, output=str(out)) as pool:
        assert dict(pool.run(shout, [7])) == {0: 7}
    assert out.read_text().splitlines() == ["stdout 7", "stderr 7"]


def test_pool_refuses_a_bad_worker_count():
    with pytest.raises(ConfigError, match="--workers"):
        LocalPool(0)


def _closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_probe_refuses_an_address_where_nothing_listens():
    port = _closed_port()
    with pytest.raises(ClusterError, match=f"no Ray cluster answers at 127.0.0.1:{port}"):
        probe(f"127.0.0.1:{port}")
    with pytest.raises(ClusterError, match="no Ray cluster answers"):
        probe(f"ray://127.0.0.1:{port}")


def test_probe_accepts_a_listening_address():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        probe(f"127.0.0.1:{s.getsockname()[1]}")


def test_probe_refuses_a_port_that_is_not_a_number():
    with pytest.raises(ConfigError, match="the port must be a number"):
        probe("10.0.0.5:head")


def die(_: int) -> int:
    os._exit(9)  # as a worker killed from outside ends: no exception, no result


def test_a_worker_that_dies_is_one_clear_error():
    with LocalPool(1) as pool, pytest.raises(WorkerError, match="a worker process died"):
        list(pool.run(die, [0]))


class _Scene:
    def __init__(self, name: str, closed: list[str]) -> None:
        self.name, self._closed = name, closed

    def close(self) -> None:
        self._closed.append(self.name)


def test_a_worker_cache_builds_once_per_key_and_closes_the_oldest_to_make_room() -> None:
    closed: list[str] = []
    built: list[str] = []

    def build(name: str):
        built.append(name)
        return _Scene(name, closed)

    cache = WorkerCache(size=2)
    a = cache.get("a", lambda: build("a"))
    assert cache.get("a", lambda: build("a")) is a
    cache.get("b", lambda: build("b"))
    cache.get("c", lambda: build("c"))
    assert built == ["a", "b", "c"] and closed == ["a"] and len(cache) == 2
    with pytest.raises(ConfigError):
        WorkerCache(size=0)


def _half_sent_result(marker: str) -> None:
    """Write the start of a result message to the pool's result pipe, then work on: what a
    worker killed part-way through sending its result leaves behind."""
    frame = sys._getframe()
    while "result_queue" not in frame.f_locals:
        frame = frame.f_back
    writer = frame.f_locals["result_queue"]._writer
    os.write(writer.fileno(), struct.pack("!i", 1 << 20) + b"partial")
    Path(marker).touch()
    time.sleep(600)


ABORT_THEN_EXIT = """
import sys, time
from pathlib import Path
from pvp.executor import LocalPool
from tests.test_executor import _half_sent_result
marker = Path(sys.argv[1])
pool = LocalPool(1)
results = pool.run(_half_sent_result, [str(marker)])
next_result = __import__("threading").Thread(target=lambda: next(results, None), daemon=True)
next_result.start()
while not marker.exists():
    time.sleep(0.05)
pool.abort()
"""


def test_python_exits_after_an_abort_that_cut_a_result_short(tmp_path):
    # The pool's manager thread, left reading a message that will never end, once held the
    # interpreter's exit for ever after Ctrl-C.
    root = Path(__file__).resolve().parents[1]
    proc = subprocess.run(
        [sys.executable, "-c", ABORT_THEN_EXIT, str(tmp_path / "sent")],
        cwd=root,
        env=dict(os.environ, PYTHONPATH=str(root)),
        timeout=60,
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr


def _alive(pid: int) -> bool:
    """Whether process ``pid`` still runs (a zombie no longer does)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except FileNotFoundError:
        return False
    return stat.rpartition(")")[2].split()[0] != "Z"


def _gone_within(pid: int, seconds: float) -> bool:
    deadline = time.monotonic() + seconds
    while _alive(pid):
        if time.monotonic() > deadline:
            return False
        time.sleep(0.1)
    return True


def sleep_or_fail(pid_file: str) -> None:
    """Write this worker's pid to ``pid_file`` and work on; or, given "fail:<pid_file>", fail
    once the other job has started."""
    if pid_file.startswith("fail:"):
        started = Path(pid_file.removeprefix("fail:"))
        while not started.exists():
            time.sleep(0.05)
        raise DatasetError("the first collection failed")
    tmp = Path(pid_file + ".tmp")
    tmp.write_text(str(os.getpid()))
    tmp.replace(pid_file)
    time.sleep(600)


def test_a_failed_job_ends_the_jobs_still_running(tmp_path):
    pid_file = str(tmp_path / "sibling.pid")
    pool = LocalPool(2)
    try:
        with pytest.raises(DatasetError, match="first collection failed"):
            list(pool.run(sleep_or_fail, [pid_file, f"fail:{pid_file}"]))
        # Ended before the error reached the caller, not left to work on while close() waits.
        assert not _alive(int(Path(pid_file).read_text()))
    finally:
        if Path(pid_file).exists() and _alive(int(Path(pid_file).read_text())):
            os.kill(int(Path(pid_file).read_text()), signal.SIGKILL)  # or close() waits on it
        pool.close()


WORK_UNTIL_KILLED = """
import sys
from pvp.executor import LocalPool
from tests.test_executor import sleep_or_fail
list(LocalPool(1).run(sleep_or_fail, [sys.argv[1]]))
"""


@pytest.mark.parametrize("signum", [signal.SIGKILL, signal.SIGTERM])
def test_workers_end_when_their_parent_is_killed(tmp_path, signum):
    root = Path(__file__).resolve().parents[1]
    pid_file = tmp_path / "worker.pid"
    parent = subprocess.Popen(
        [sys.executable, "-c", WORK_UNTIL_KILLED, str(pid_file)],
        cwd=root,
        env=dict(os.environ, PYTHONPATH=str(root)),
    )
    try:
        deadline = time.monotonic() + 120
        while not pid_file.exists():
            assert parent.poll() is None and time.monotonic() < deadline, "no worker started"
            time.sleep(0.1)
        worker = int(pid_file.read_text())
        parent.send_signal(signum)
        parent.wait(timeout=30)
        assert _gone_within(worker, 30), "the worker outlived its parent"
    finally:
        parent.kill()
        parent.wait()
        if pid_file.exists() and _alive(int(pid_file.read_text())):
            os.kill(int(pid_file.read_text()), signal.SIGKILL)


def quick_then_slow(x: int) -> int:
    if x > 0:
        time.sleep(30)
    return x


def test_workers_ended_after_the_parent_stopped_reading_raise_nothing_in_the_pools_thread(
    monkeypatch,
) -> None:
    # Ctrl-C closes the reading loop, its jobs not yet started still pending, and abort()
    # then ends the workers. When the pool's thread saw the ended worker before the shutdown
    # (a busy machine), Python 3.11's thread failed on any future cancelled from outside it
    # and printed a traceback above the command's one-line message.
    import threading

    raised: list[BaseException] = []
    monkeypatch.setattr(threading, "excepthook", lambda args: raised.append(args.exc_value))
    pool = LocalPool(1)
    results = pool.run(quick_then_slow, list(range(8)))
    assert next(results) == (0, 0)
    results.close()
    manager = pool._pool._executor_manager_thread
    for process in list(pool._pool._processes.values()):
        process.kill()  # the ended worker reaches the pool's thread first
    manager.join(timeout=30)
    pool.abort()
    assert not manager.is_alive()
    assert raised == []
