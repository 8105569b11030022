"""Sphinx configuration of the rss6-pin documentation.

The guides are Markdown pages (myst-parser); the API reference is generated at every build from the installed
package's docstrings (``sphinx.ext.autosummary`` with ``:recursive:``, NumPy-style docstrings read by numpydoc), so
it follows whatever modules the package holds.  Build it with
``python -m sphinx -W --keep-going -b html docs docs/_build/html``.
"""

from __future__ import annotations

import re
import shutil
from importlib.metadata import version as _version
from pathlib import Path

project = "rss6-pin"
author = "the rss6-pin authors"
copyright = "2026, the rss6-pin authors"
release = _version("rss6-pin")
version = release

extensions = [
    "myst_parser",
    "numpydoc",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
]

source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
root_doc = "index"
templates_path = ["_templates"]
exclude_patterns = ["_build", "Thumbs.db", ".DS_Store"]

# The API pages are written by autosummary into api/ at every build; the folder is emptied first, so that a module
# that was renamed or removed leaves no page behind.
_API = Path(__file__).parent / "api"
shutil.rmtree(_API, ignore_errors=True)

# -- Markdown -----------------------------------------------------------------------------------------------------
myst_enable_extensions = ["colon_fence", "deflist"]
myst_heading_anchors = 3

# -- API reference --------------------------------------------------------------------------------------------------
autosummary_generate = True
autosummary_imported_members = False
autosummary_ignore_module_all = True
# rss6_pin.analysis and rss6_pin.controllers are installed from the top-level folders analysis/ and controllers/;
# the API page lists them beside rss6_pin, and the module template leaves them out of rss6_pin's own list, so
# that an editable and a regular install give the same pages.
autosummary_context = {"documented_apart": ["rss6_pin.analysis", "rss6_pin.controllers"]}
autodoc_default_options = {"members": True, "ignore-module-all": True, "member-order": "bysource"}
# Type hints appear in the signatures; the docstrings' Parameters sections name the types and units.
autodoc_typehints = "signature"
autodoc_typehints_format = "short"
autodoc_preserve_defaults = True
# A class's methods and attributes are documented on its module's page by autodoc; numpydoc's own tables of
# members would list each of them a second time.
numpydoc_show_class_members = False
numpydoc_show_inherited_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False

# -- HTML -----------------------------------------------------------------------------------------------------------
html_theme = "pydata_sphinx_theme"
html_title = "rss6-pin"
html_static_path: list[str] = []
# The standalone replay page (meshcat inline, no external resource) is copied beside the pages as it is.
html_extra_path = ["view_replay.html"]
# Without a default mode the theme's script logs "Got invalid theme mode" to the console on a first visit.
html_context = {"default_mode": "auto"}
html_theme_options = {
    "navigation_depth": 2,
    "show_toc_level": 2,
    "secondary_sidebar_items": ["page-toc"],
    "footer_start": ["copyright"],
    "footer_end": ["sphinx-version"],
}
html_show_sourcelink = False


# -- Docstrings as the package writes them -----------------------------------------------------------------------
# The docstrings are NumPy-style reStructuredText whose formulas are plain text: |x| is an absolute value or a norm,
# never a substitution; runs/*.npz is a file pattern, never emphasis; and an indented block after a colon is a
# displayed formula or diagram.  Before numpydoc reads a docstring, those characters are escaped outside inline
# literals, roles and literal blocks, and a displayed block becomes a literal block, so that each prints as written.
_INLINE_LITERAL = re.compile(r"(?::[\w:.-]+:)?``.+?``|(?::[\w:.-]+:)?`[^`]+`_{0,2}")
_PLAIN_TEXT = re.compile(r"\||(?<=/)\*")


def _escape_plain_text(text: str) -> str:
    pieces, start = [], 0
    for match in _INLINE_LITERAL.finditer(text):
        pieces.append(_PLAIN_TEXT.sub(lambda m: "\\" + m.group(0), text[start:match.start()]))
        pieces.append(match.group(0))
        start = match.end()
    pieces.append(_PLAIN_TEXT.sub(lambda m: "\\" + m.group(0), text[start:]))
    return "".join(pieces)


def _indent(line: str) -> int:
    return len(line) - len(line.lstrip())


def _introduces_display(lines: list[str], index: int) -> bool:
    """Whether line ``index`` ends with one colon and a blank line and a more indented block follow it."""
    line = lines[index].rstrip()
    return (line.endswith(":") and not line.endswith("::") and index + 2 < len(lines)
            and not lines[index + 1].strip() and lines[index + 2].strip() != ""
            and _indent(lines[index + 2]) > _indent(line))


def escape_docstring(app, what, name, obj, options, lines: list[str]) -> None:
    """Escape a docstring's plain-text characters and mark its displays literal; literal blocks stay as they are."""
    literal_below = None
    for index, line in enumerate(lines):
        if line.strip() and literal_below is not None and _indent(line) <= literal_below:
            literal_below = None
        if literal_below is not None or line.lstrip().startswith(">>>"):
            continue
        lines[index] = _escape_plain_text(line)
        if _introduces_display(lines, index):
            lines[index] = lines[index].rstrip() + ":"
        if lines[index].rstrip().endswith("::"):
            literal_below = _indent(line)


def setup(app) -> None:
    # Before numpydoc (priority 500) turns the docstring's sections into reStructuredText.
    app.connect("autodoc-process-docstring", escape_docstring, priority=100)
