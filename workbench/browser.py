"""Drive Debian's headless chromium with playwright's sync API (for tests and smoke checks).

Playwright's sync objects belong to the thread that created them: use one
:class:`HeadlessBrowser` from one thread only.
"""

from __future__ import annotations

import importlib.util
import logging
import os
import shutil
import tempfile
from pathlib import Path
from types import TracebackType

from workbench.errors import BrowserUnavailableError

logger = logging.getLogger(__name__)

CHROMIUM_PATH = "/usr/bin/chromium"
CHROMIUM_ARGS: tuple[str, ...] = (
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
)


def chromium_available(executable: str = CHROMIUM_PATH) -> bool:
    """Whether headless browser tests can run here.

    Args:
        executable: Path of the chromium binary.

    Returns:
        True if the binary is executable and playwright is importable.
    """
    return (
        os.path.isfile(executable)
        and os.access(executable, os.X_OK)
        and importlib.util.find_spec("playwright") is not None
    )


class HeadlessBrowser:
    """One headless chromium page, with a throwaway profile.

    Use as a context manager, or call :meth:`close`.
    """

    def __init__(
        self,
        executable: str = CHROMIUM_PATH,
        viewport: tuple[int, int] = (1024, 768),
    ) -> None:
        """Launch chromium.

        Args:
            executable: Path of the chromium binary.
            viewport: Page size (width, height) in CSS pixels.

        Raises:
            BrowserUnavailableError: If chromium or playwright is missing.
        """
        if not chromium_available(executable):
            raise BrowserUnavailableError(
                f"headless chromium is not available at {executable} (or playwright is "
                "missing); install it with `apt-get install -y chromium`"
            )
        from playwright.sync_api import sync_playwright

        self._profile = tempfile.mkdtemp(prefix="pvp-chromium-")
        self._playwright = sync_playwright().start()
        try:
            self._context = self._playwright.chromium.launch_persistent_context(
                self._profile,
                executable_path=executable,
                headless=True,
                args=list(CHROMIUM_ARGS),
                viewport={"width": viewport[0], "height": viewport[1]},
            )
        except Exception:
            self._playwright.stop()
            shutil.rmtree(self._profile, ignore_errors=True)
            raise
        self.page = self._context.pages[0] if self._context.pages else self._context.new_page()

    def open(self, url: str, ready_button: str = "Record", timeout_s: float = 30.0) -> None:
        """Load a viser page and wait until its GUI is usable.

        Args:
            url: Page address, e.g. "http://127.0.0.1:8080".
            ready_button: Name of a button whose visibility means the GUI has arrived.
            timeout_s: How long to wait for it.
        """
        self.page.goto(url, timeout=timeout_s * 1000)
        self.page.get_by_role("button", name=ready_button, exact=True).wait_for(
            state="visible", timeout=timeout_s * 1000
        )
        logger.debug("page ready: %s", url)

    def new_page(self):
        """Another page (tab) of the same browser: to the viser server, another client.

        Returns:
            A playwright ``Page``.
        """
        return self._context.new_page()

    def click_button(self, name: str, *, exact: bool = True, timeout_s: float = 10.0) -> None:
        """Click a button by its accessible name.

        Args:
            name: The button's label.
            exact: Match the whole label (case-sensitive) rather than a substring.
            timeout_s: How long to wait for the button to become clickable.
        """
        self.page.get_by_role("button", name=name, exact=exact).click(timeout=timeout_s * 1000)

    def screenshot(self, path: str | Path) -> Path:
        """Write the current page to a PNG.

        Args:
            path: Output file.

        Returns:
            The path written.
        """
        out = Path(path)
        self.page.screenshot(path=str(out))
        return out

    def close(self) -> None:
        """Close the browser and delete its profile."""
        try:
            self._context.close()
        finally:
            self._playwright.stop()
            shutil.rmtree(self._profile, ignore_errors=True)

    def __enter__(self) -> HeadlessBrowser:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()
