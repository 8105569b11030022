"""Screenshots of pages in headless Chromium, with the page's console messages.

Chromium is driven by its own command line (``--headless --screenshot``): no driver, no extra Python
package and no debugging port, so nothing can be left listening; the console is read from Chromium's log on
stderr (``--enable-logging=stderr``).  Each run gets a fresh profile folder, and the flags that make Chromium
phone home are off (a closed network refuses those connections).  WebGL runs on SwiftShader, Chromium's
software renderer (``--enable-unsafe-swiftshader``: the pages are our own, trusted content).
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

from rss6_pin.checks import finite_number
from rss6_pin.errors import BrowserError, BrowserNotFoundError, InvalidInputError, Rss6Error

#: Executable names tried in order on the PATH.
CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
#: Window size of a screenshot [px].
WINDOW_PX = (1280, 900)
#: Virtual time the page gets to load and render before the screenshot [ms] (meshcat draws within ~1 s).
VIRTUAL_TIME_MS = 4000
#: Wall-clock limit of one Chromium run [s]; a run that takes longer is stopped and reported.
TIMEOUT_S = 90.0

_FLAGS = (
    "--headless", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader", "--use-angle=swiftshader",
    "--disable-quic", "--no-first-run", "--disable-background-networking", "--disable-component-update",
    "--disable-sync", "--hide-scrollbars", "--enable-logging=stderr", "--v=0",
)
_CONSOLE = re.compile(r":(INFO|WARNING|ERROR|FATAL):CONSOLE[^\]]*\] \"(.*)\", source: (.*)$")
#: Console messages that are Chromium's own notes about software WebGL, not errors of the page.
_BENIGN = ("GPU stall due to ReadPixels", "Automatic fallback to software WebGL")


#: Prefix of ``console.error`` messages once :data:`ERROR_HOOK` ran.
ERROR_PREFIX = "console.error:"
#: A script every page runs first, so that its ``console.error`` messages can be told apart in Chromium's log.
ERROR_HOOK = ("<script>(function () { const error = console.error.bind(console); "
              f'console.error = (...args) => error("{ERROR_PREFIX}", ...args); }})();</script>')


@dataclass(frozen=True)
class Screenshot:
    """A screenshot and what the page said while it was taken.

    Attributes
    ----------
    path : Path
        The PNG written.
    console : tuple of (level, message) pairs
        Every console message of the page (level ``INFO``, ``WARNING`` or ``ERROR``).
    """

    path: Path
    console: tuple[tuple[str, str], ...]

    @property
    def errors(self) -> tuple[str, ...]:
        """Console errors and uncaught exceptions of the page.

        Chromium's log gives every console message the level INFO, so ``console.error`` is recognised by the
        prefix :data:`ERROR_HOOK` gives it (every page of rss6 runs that hook first), uncaught exceptions by
        Chromium's own "Uncaught" prefix.
        """
        return tuple(message for level, message in self.console
                     if (level in ("ERROR", "FATAL") or message.startswith(("Uncaught", ERROR_PREFIX)))
                     and not any(note in message for note in _BENIGN))


def find_chromium() -> str:
    """Path of the Chromium executable: ``$RSS6_CHROMIUM``, else the first of :data:`CHROMIUM_NAMES` on PATH."""
    explicit = os.environ.get("RSS6_CHROMIUM")
    if explicit:
        if not (Path(explicit).is_file() and os.access(explicit, os.X_OK)):
            raise InvalidInputError("RSS6_CHROMIUM", explicit, "is not an executable file")
        return explicit
    for name in CHROMIUM_NAMES:
        found = shutil.which(name)
        if found:
            return found
    raise BrowserNotFoundError(CHROMIUM_NAMES)


def chromium_available() -> bool:
    """Whether :func:`find_chromium` finds a browser."""
    try:
        find_chromium()
    except Rss6Error:
        return False
    return True


def screenshot(url_or_path: str | os.PathLike, png_path: str | os.PathLike, window_px: tuple[int, int] = WINDOW_PX,
               virtual_time_ms: float = VIRTUAL_TIME_MS) -> Screenshot:
    """Open a page (a file path, or a ``file:``/``http:`` URL) in headless Chromium and save a PNG of it.

    Raises
    ------
    BrowserNotFoundError
        Without Chromium (the message says how to install it).
    BrowserError
        If Chromium wrote no screenshot within :data:`TIMEOUT_S`.
    """
    png = Path(png_path).resolve()
    shot = png.with_name(f".{png.name}.tmp{os.getpid()}.png")
    try:
        run = _run_chromium(url_or_path, [f"--screenshot={shot}"], window_px, virtual_time_ms)
        if not shot.is_file():
            tail = "\n".join(run.stderr.strip().splitlines()[-5:])
            raise BrowserError(str(url_or_path), f"Chromium wrote no screenshot (exit {run.returncode}): {tail}")
        os.replace(shot, png)
    finally:
        shot.unlink(missing_ok=True)
    return Screenshot(path=png, console=tuple(_console_messages(run.stderr)))


@dataclass(frozen=True)
class PageDom:
    """The page's DOM after its scripts ran, and its console messages (see :class:`Screenshot`)."""

    html: str
    console: tuple[tuple[str, str], ...]

    errors = Screenshot.errors


def dom(url_or_path: str | os.PathLike, window_px: tuple[int, int] = WINDOW_PX,
        virtual_time_ms: float = VIRTUAL_TIME_MS) -> PageDom:
    """Open a page in headless Chromium and return its serialised DOM once its scripts have run."""
    run = _run_chromium(url_or_path, ["--dump-dom"], window_px, virtual_time_ms)
    if "<html" not in run.stdout:
        raise BrowserError(str(url_or_path), f"Chromium returned no DOM (exit {run.returncode})")
    return PageDom(html=run.stdout, console=tuple(_console_messages(run.stderr)))


def _run_chromium(url_or_path: str | os.PathLike, action: list[str], window_px: tuple[int, int],
                  virtual_time_ms: float) -> subprocess.CompletedProcess:
    width, height = (int(finite_number("window_px", v, positive=True)) for v in window_px)
    budget = int(finite_number("virtual_time_ms", virtual_time_ms, positive=True))
    url = str(url_or_path)
    if "://" not in url:
        url = Path(url).resolve().as_uri()
    executable = find_chromium()
    with tempfile.TemporaryDirectory(prefix="rss6-chromium-") as profile:
        command = [executable, *_FLAGS, f"--user-data-dir={profile}", *action,
                   f"--window-size={width},{height}", f"--virtual-time-budget={budget}", url]
        try:
            return subprocess.run(command, capture_output=True, text=True, timeout=TIMEOUT_S,
                                  stdin=subprocess.DEVNULL, check=False)
        except subprocess.TimeoutExpired as exc:
            raise BrowserError(url, f"Chromium did not finish within {TIMEOUT_S:g} s") from exc


def _console_messages(log: str) -> list[tuple[str, str]]:
    messages = []
    for line in log.splitlines():
        match = _CONSOLE.search(line)
        if match:
            messages.append((match.group(1), match.group(2)))
    return messages
