"""The documentation in docs/: every page reachable from the index, every image and local link present, and the
built index opened in headless Chromium.

The first tests read the Markdown sources and build nothing (the build itself runs in .ci/run, with warnings as
errors). The browser test opens ``docs/_build/html/index.html`` where it has been built and Chromium is installed,
and is skipped, with the reason, otherwise.
"""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import pytest

from rss6_pin.viz.browser import ERROR_HOOK, chromium_available, dom

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
BUILT_INDEX = DOCS / "_build" / "html" / "index.html"
#: Folders of docs/ that hold no pages of their own: the build's output, the generated API pages, the templates.
NOT_PAGES = ("_build", "api", "_templates")

_TOCTREE = re.compile(r"^```\{toctree\}[^\n]*\n(.*?)^```", re.MULTILINE | re.DOTALL)
#: Markdown images ![alt](target "title"), MyST image and figure directives, and HTML <img src>.
_IMAGES = (re.compile(r"!\[[^\]]*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)"),
           re.compile(r"^```\{(?:image|figure)\}\s*(\S+)", re.MULTILINE),
           re.compile(r"<img\s[^>]*src=\"([^\"]+)\""))
#: Markdown links [text](target) that are not images, and HTML <a href>.
_LINKS = (re.compile(r"(?<!!)\[[^\]]*\]\(\s*<?([^)\s>]+)>?\s*\)"), re.compile(r"<a\s[^>]*href=\"([^\"]+)\""))
_FENCE = re.compile(r"^```(?!\{).*?^```", re.MULTILINE | re.DOTALL)


def _pages() -> dict[str, Path]:
    """Every Markdown page of docs/, by its document name (its path below docs/, without the suffix)."""
    pages = {}
    for path in sorted(DOCS.rglob("*.md")):
        relative = path.relative_to(DOCS)
        if relative.parts[0] not in NOT_PAGES:
            pages[relative.with_suffix("").as_posix()] = path
    return pages


def _toctree_entries(path: Path) -> list[str]:
    """Document names a page's toctrees list (captions and options skipped, "Title <name>" entries read)."""
    folder = path.relative_to(DOCS).parent
    entries = []
    for block in _TOCTREE.findall(path.read_text(encoding="utf-8")):
        for line in block.splitlines():
            line = line.strip()
            if not line or line.startswith(":"):
                continue
            target = re.sub(r"^.*<(.+)>$", r"\1", line).removesuffix(".md")
            entries.append(target.lstrip("/") if target.startswith("/") else (folder / target).as_posix())
    return entries


def _prose(path: Path) -> str:
    """A page's text without its code blocks (a shell example's ``![...]`` or ``[...](...)`` is not a reference)."""
    return _FENCE.sub("", path.read_text(encoding="utf-8"))


def _is_local(target: str) -> bool:
    return not re.match(r"^[a-z][a-z0-9+.-]*:", target) and not target.startswith("#")


def _missing_targets(path: Path, patterns) -> list[str]:
    missing = []
    text = _prose(path)
    for pattern in patterns:
        for target in pattern.findall(text):
            file = target.split("#")[0]
            if _is_local(target) and file and not (path.parent / file).exists():
                missing.append(target)
    return missing


def test_every_page_is_reachable_from_the_index_toctree():
    pages = _pages()
    assert "index" in pages
    reached, todo = set(), ["index"]
    while todo:
        name = todo.pop()
        if name in reached:
            continue
        reached.add(name)
        for entry in _toctree_entries(pages[name]):
            assert entry in pages, f"{name}.md lists {entry!r} in a toctree, and docs/ has no such page"
            todo.append(entry)
    assert set(pages) - reached == set(), "pages no toctree leads to from the index"


def test_every_image_a_page_shows_exists():
    shown = set()
    for path in _pages().values():
        assert _missing_targets(path, _IMAGES) == [], path.name
        shown |= {(path.parent / target).resolve() for pattern in _IMAGES for target in pattern.findall(_prose(path))}
    assert {png.resolve() for png in DOCS.glob("*.png")} - shown == set(), "figures of docs/ that no page shows"


def test_every_local_link_of_the_pages_and_the_readme_exists():
    for path in [*_pages().values(), ROOT / "README.md"]:
        assert _missing_targets(path, _LINKS) == [], path.name
    assert _missing_targets(ROOT / "README.md", _IMAGES) == []


@pytest.mark.skipif(not chromium_available(), reason="no Chromium on this machine (.ci/run installs it)")
@pytest.mark.skipif(not BUILT_INDEX.is_file(),
                    reason="docs are not built: python -m sphinx -W --keep-going -b html docs docs/_build/html")
def test_built_index_opens_in_a_browser_with_a_title_and_no_console_error(tmp_path):
    # A copy of the site whose index runs the console hook first, so that console.error calls are told apart in
    # Chromium's log (the pages of rss6 itself carry that hook; Sphinx's do not). The built site stays untouched.
    site = tmp_path / "html"
    shutil.copytree(BUILT_INDEX.parent, site)
    index = site / "index.html"
    page = index.read_text(encoding="utf-8")
    assert "<head>" in page
    index.write_text(page.replace("<head>", "<head>" + ERROR_HOOK, 1), encoding="utf-8")
    result = dom(index, window_px=(1280, 900), virtual_time_ms=2000)
    title = re.search(r"<title>(.*?)</title>", result.html, re.DOTALL)
    assert title is not None and "rss6-pin" in title.group(1)
    assert "<h1>rss6-pin" in result.html or ">rss6-pin<" in result.html
    assert 'href="reproduction.html"' in result.html  # the guides are linked from the index
    assert result.errors == ()
