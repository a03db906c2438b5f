"""Advisory locks that keep two writers off one output (a dataset, a run folder).

A lock is ``flock`` on a small lock file beside (or inside) what it guards. It is held for
the whole write and let go at :meth:`OutputLock.release`, at exit, and by the kernel when
the process dies (even by SIGKILL), so a crashed writer never leaves a stale lock. The lock
file is removed on release; a writer that finds the name pointing at another file after
locking (it was removed and made again by a release in between) locks the new one.

flock locks belong to an open file, not to a process: a second lock of the same file in the
same process is refused too (two jobs of the terminal app on one file).
"""

from __future__ import annotations

import fcntl
import os
from pathlib import Path

from pvp.errors import OutputError


class OutputLock:
    """An exclusive lock on ``lock_file``, taken at once or refused.

    Args:
        lock_file: The lock file (made if missing; its folder must exist).
        what: What the lock guards, for the refusal (e.g. the dataset's path).
        option: The option the refusal asks to change.

    Raises:
        OutputError: Another writer holds the lock, or the lock file cannot be made.
    """

    def __init__(self, lock_file: str | os.PathLike[str], what: str, option: str = "--out") -> None:
        self.path = Path(lock_file)
        self._fd: int | None = None
        while self._fd is None:
            fd = self._open(what)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = os.pread(fd, 32, 0).decode(errors="replace").strip()
                os.close(fd)
                by = f" (process {holder})" if holder.isdigit() else ""
                raise OutputError(
                    f"{what} is being written by another run{by}; wait for it to finish or "
                    f"choose another {option}"
                ) from None
            if self._is_current(fd):
                self._fd = fd
            else:  # removed by a release between our open and our lock: lock the new file
                os.close(fd)
        os.ftruncate(self._fd, 0)
        os.write(self._fd, f"{os.getpid()}\n".encode())  # who holds it, for a person's eyes

    def _open(self, what: str) -> int:
        try:
            return os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o666)
        except OSError as exc:
            raise OutputError(f"cannot write {what}: {exc.strerror or exc}") from None

    def _is_current(self, fd: int) -> bool:
        try:
            return os.stat(self.path).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            return False

    @property
    def held(self) -> bool:
        """Whether this object still holds the lock."""
        return self._fd is not None

    def release(self) -> None:
        """Remove the lock file and let go of the lock (again: nothing)."""
        if self._fd is None:
            return
        self.path.unlink(missing_ok=True)  # while locked: no other writer holds this file
        os.close(self._fd)
        self._fd = None

    def __enter__(self) -> OutputLock:
        return self

    def __exit__(self, *exc) -> None:
        self.release()

    def __del__(self) -> None:  # a writer dropped without close() lets go at once
        self.release()


def dataset_lock_file(path: str | os.PathLike[str]) -> Path:
    """The lock file of a dataset file: hidden, beside it."""
    path = Path(path)
    return path.with_name(f".{path.name}.lock")
