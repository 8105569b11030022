"""Export a page as HTML and/or as a PNG screenshot taken in headless Chromium.

A page is offline by construction (:mod:`rss6_pin.viz.page`); :func:`external_resources` proves it, and
:func:`export_page` refuses to write a page that would reach the network.  A PNG is refused when Chromium
draws nothing (a blank screenshot).
"""

from __future__ import annotations

import os
import re
import tempfile
from dataclasses import dataclass
from pathlib import Path

from rss6_pin.errors import BrowserError, InvalidInputError
from rss6_pin.files import write_text_atomic

from .browser import find_chromium, screenshot
from .pixels import is_blank, read_png

#: An attribute, CSS url() or script call that would load an http(s) or protocol-relative resource.
_EXTERNAL = re.compile(r"""(?:\b(?:src|href|action|poster|data)\s*=\s*["']?\s*|url\(\s*["']?|"""
                       r"""\b(?:fetch|import|importScripts)\s*\(\s*["'])(?:https?:)?//""", re.IGNORECASE)


def external_resources(html_text: str) -> list[str]:
    """The places where a page would load something over the network (empty for an offline page)."""
    return [html_text[max(m.start() - 40, 0):m.end() + 40] for m in _EXTERNAL.finditer(html_text)]


@dataclass(frozen=True)
class Exported:
    """What :func:`export_page` wrote, and the page's console errors (from the screenshot, if one was taken)."""

    html_path: Path | None
    png_path: Path | None
    console_errors: tuple[str, ...]


def export_page(html_text: str, html_path: str | os.PathLike | None = None,
                png_path: str | os.PathLike | None = None, at_s: float | None = None) -> Exported:
    """Write ``html_text`` to ``html_path`` and/or a screenshot of it to ``png_path`` (both atomically).

    Parameters
    ----------
    at_s : float, optional
        For an animated page: the instant [s] the screenshot shows (the page is opened with ``#t=at_s``).

    Raises
    ------
    InvalidInputError
        If neither output is given, or the page references an external resource.
    BrowserNotFoundError, BrowserError
        Without Chromium, or if its screenshot is blank.
    """
    if html_path is None and png_path is None:
        raise InvalidInputError("output", None, "give an HTML file, a PNG file or both")
    external = external_resources(html_text)
    if external:
        raise InvalidInputError("page", external[0], "references an external resource; pages must be offline")
    if png_path is not None:
        find_chromium()  # fail before writing anything when the screenshot cannot be taken
    written = None if html_path is None else write_text_atomic(html_path, html_text)
    if png_path is None:
        return Exported(written, None, ())
    with tempfile.TemporaryDirectory(prefix="rss6-page-") as folder:
        source = written if written is not None else write_text_atomic(Path(folder) / "page.html", html_text)
        url = Path(source).resolve().as_uri() + ("" if at_s is None else f"#t={float(at_s):.6g}")
        shot = screenshot(url, png_path)
    if is_blank(read_png(shot.path)):
        raise BrowserError(str(shot.path), "the screenshot is blank: Chromium drew nothing (is WebGL available?)")
    return Exported(written, shot.path, shot.errors)
