"""Reads the tabs start with (the scene's objects, the datasets, a folder's study) off the UI
thread, on daemon threads: each first imports MuJoCo, h5py, torch or SciPy, and a quit in the
meantime must not wait for that. A thread worker would hold the exit: asyncio joins its
executor's threads when the app's loop ends, and Python joins them again at exit.
"""

from __future__ import annotations

import asyncio
import contextlib
import threading
from collections.abc import Callable
from typing import Any, TypeVar

T = TypeVar("T")


async def off_thread(read: Callable[..., T], *args: Any) -> T:
    """``read(*args)`` on a daemon thread of its own; its result or its error, awaited.

    Nothing of it outlives the app but the thread: a read whose awaiting worker was cancelled,
    or whose app has ended, is dropped when it returns.
    """
    loop = asyncio.get_running_loop()
    future: asyncio.Future[T] = loop.create_future()

    def deliver(outcome: tuple[bool, Any]) -> None:
        if future.done():  # the awaiting worker was cancelled
            return
        ok, value = outcome
        if ok:
            future.set_result(value)
        else:
            future.set_exception(value)

    def run() -> None:
        try:
            outcome: tuple[bool, Any] = (True, read(*args))
        except Exception as exc:  # noqa: BLE001 - raised where the result is awaited
            outcome = (False, exc)
        with contextlib.suppress(RuntimeError):  # the app's loop has closed: nobody waits
            loop.call_soon_threadsafe(deliver, outcome)

    name = f"read: {getattr(read, '__name__', 'start-up')}"
    threading.Thread(target=run, name=name, daemon=True).start()
    return await future
