"""A small report document written as Markdown, as a standalone HTML page, and as an ``index.html``.

A report is a list of blocks (headings, paragraphs, tables, figures, embedded scenes); the renderers turn the
same list into ``report.md``, ``report.html`` and ``index.html``, so they never disagree.  Figures are PNG
files beside the report and scenes standalone meshcat pages beside it (:mod:`rss6_pin.viz.viewer`), referenced by
name.

Made for a person reading it: a table scrolls inside its own box rather than overflowing a narrow window,
no number is broken across lines, and rounding noise (a value below 1e-12 of the largest magnitude in its
row and of its column, or a negative zero) is printed as 0.  ``index.html`` adds a table of contents and
links to every file.
"""

from __future__ import annotations

import dataclasses
import html
import math
import platform
import re
import shlex
import sys
from dataclasses import dataclass, field

from rss6_pin.design import Design
from rss6_pin.files import VERSION
from rss6_pin.tables import markdown_table

#: A table cell that is one number (optionally signed, decimal or scientific), and nothing else.
_NUMBER = re.compile(r"^\s*[-+−]?(\d+\.?\d*|\.\d+)([eE][-+−]?\d+)?\s*$")
#: Relative size below which a number is rounding noise of the largest magnitude in its column.
NOISE = 1e-12

_STYLE = (
    "body{font-family:sans-serif;max-width:1100px;margin:1.5em auto;padding:0 1em;line-height:1.4}"
    ".table-wrap{overflow-x:auto;max-width:100%;margin:1em 0}"
    "table{border-collapse:collapse}td,th{border:1px solid #999;padding:3px 8px;text-align:right;"
    "white-space:nowrap;font-variant-numeric:tabular-nums}th{background:#eee}"
    "td:first-child,th:first-child{text-align:left}caption{text-align:left;font-style:italic;padding:2px 0}"
    "img{max-width:100%;height:auto}figure{margin:1em 0}figcaption{font-style:italic}"
    "iframe.scene{width:100%;height:70vh;min-height:320px;border:1px solid #999}"
    "nav ul{columns:2 18em}"
)
#: Runs first in every page, so that console errors stand out in a headless browser's log
#: (:data:`rss6_pin.viz.browser.ERROR_HOOK`, repeated here: this module imports nothing of the viewer).
_ERROR_HOOK = ("<script>(function () { const error = console.error.bind(console); "
               'console.error = (...args) => error("console.error:", ...args); })();</script>')


def _value(cell: str) -> float | None:
    return float(cell.replace("−", "-")) if _NUMBER.match(cell) else None


def denoise(rows: list[list[str]]) -> list[list[str]]:
    """Rows with rounding noise printed as 0; other cells unchanged.

    A number is noise when it is zero (``-0.000``) or at most :data:`NOISE` times the largest magnitude of
    both its row and its column (tables here hold one quantity per row or one per column; taking the smaller
    scale of the two never zeroes a small but real value that shares its column with large ones of another
    quantity).
    """
    values = [[_value(cell) for cell in row] for row in rows]
    width = max((len(row) for row in rows), default=0)
    column_scale = [max((abs(v[c]) for v in values if c < len(v) and v[c] is not None), default=0.0)
                    for c in range(width)]
    out = []
    for row, numbers in zip(rows, values, strict=True):
        row_scale = max((abs(v) for v in numbers if v is not None), default=0.0)
        out.append(["0" if v is not None and (v == 0.0 or abs(v) <= NOISE * min(row_scale, column_scale[c]))
                    else cell for c, (cell, v) in enumerate(zip(row, numbers, strict=True))])
    return out


#: Each Design field as a designer reads it: (what it is, unit, factor from SI).
DESIGN_UNITS: dict[str, tuple[str, str, float]] = {
    "l1": ("input link length l1", "mm", 1e3),
    "l2": ("coupler length l2", "mm", 1e3),
    "r_b": ("base radius r_b (motor points O_i)", "mm", 1e3),
    "r_p": ("platform radius r_p (points B_i)", "mm", 1e3),
    "lambda_b": ("offset angles λ_b,i of the O_i", "deg", math.degrees(1.0)),
    "lambda_p": ("offset angles λ_p,i of the B_i", "deg", math.degrees(1.0)),
    "m_l1": ("input link mass", "kg", 1.0),
    "m_l2": ("coupler mass", "kg", 1.0),
    "m_p": ("platform mass", "kg", 1.0),
    "input_link_radius": ("input link radius (solid cylinder)", "mm", 1e3),
    "coupler_radius": ("coupler radius (solid cylinder)", "mm", 1e3),
    "platform_thickness": ("platform thickness (solid disc)", "mm", 1e3),
    "rotor_inertia": ("rotor inertia J_m", "g·cm²", 1e7),
    "viscous_friction": ("motor viscous friction K_v", "N·m·s/rad", 1.0),
    "link_damping": ("link damping c_d", "N·m·s/rad", 1.0),
    "phase_resistance": ("phase resistance R", "Ω", 1.0),
    "phase_inductance": ("phase inductance L", "mH", 1e3),
    "torque_constant": ("torque constant K_m", "N·m/A", 1.0),
    "rotor_teeth": ("rotor teeth N", "", 1.0),
    "payload_mass": ("payload mass (point mass)", "kg", 1.0),
    "payload_offset": ("payload offset (platform frame)", "mm", 1e3),
    "gravity_mps2": ("gravity", "m/s²", 1.0),
}


def design_rows(design: Design) -> list[list[str]]:
    """One row per Design field: what it is, its value in designer units, the unit (SI in the JSON files)."""
    rows = []
    for f in dataclasses.fields(design):
        label, unit, factor = DESIGN_UNITS[f.name]
        rows.append([label, _designer(getattr(design, f.name), factor), unit])
    return rows


#: A record key's SI suffix, the unit a designer reads and the factor to it (longest suffixes first).
SI_SUFFIXES: tuple[tuple[str, str, float], ...] = (
    ("_rad3", "deg³", math.degrees(1.0) ** 3), ("_rad_s", "deg/s", math.degrees(1.0)), ("_m3", "L", 1e3),
    ("_m2", "mm²", 1e6), ("_nm", "N·m", 1.0), ("_rad", "deg", math.degrees(1.0)), ("_kg", "kg", 1.0),
    ("_hz", "Hz", 1.0), ("_n", "N", 1.0), ("_s", "s", 1.0), ("_m", "mm", 1e3),
)


def _designer(value: object, factor: float) -> str:
    if value is None:
        return "none"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int) and factor == 1.0:
        return str(value)
    if isinstance(value, int | float):
        return f"{value * factor:.4g}"
    if isinstance(value, list | tuple):
        inner = [_designer(v, factor) for v in value]
        return ", ".join(f"[{v}]" if isinstance(item, list | tuple) else v for v, item in zip(inner, value,
                                                                                              strict=True))
    return str(value)


def _si_unit(key: str) -> tuple[str, str, float] | None:
    """(the key without its SI suffix, the designer's unit, the factor) of :data:`SI_SUFFIXES`, or None."""
    for suffix, unit, factor in SI_SUFFIXES:
        if key.endswith(suffix):
            return key.removesuffix(suffix), unit, factor
    return None


def si_rows(record: dict, omit: tuple[str, ...] = (), prefix: str = "",
            inherited: tuple[str, float] = ("", 1.0)) -> list[list[str]]:
    """A JSON record's entries as [what, value, unit] rows in designer units: the SI suffix of each key
    (:data:`SI_SUFFIXES`: ``_m`` → mm, ``_rad`` → degrees, ``_m3`` → litres ...) names the unit and is dropped
    from the label; a nested record's rows are prefixed with its key and take its unit where theirs have none;
    four significant digits; the keys ``omit`` are left out at every level."""
    rows = []
    for key, value in record.items():
        if key in omit:
            continue
        found = _si_unit(key)
        label, unit, factor = found if found is not None else (key, *inherited)
        if isinstance(value, dict):
            rows += si_rows(value, omit, f"{prefix}{label.replace('_', ' ')} / ", (unit, factor))
        else:
            rows.append([prefix + label.replace("_", " "), _designer(value, factor), unit])
    return rows


def column_format(values: list[float], digits: int = 4) -> list[str]:
    """A column's numbers with one format: as many decimals as give its largest magnitude ``digits`` significant
    digits (none for whole numbers); NaN as "—"."""
    finite = [abs(v) for v in values if math.isfinite(v)]
    largest = max(finite, default=0.0)
    decimals = 0 if largest == 0 or all(float(v).is_integer() for v in finite) else max(
        0, digits - 1 - math.floor(math.log10(largest)))
    return [f"{v:.{decimals}f}" if math.isfinite(v) else "—" for v in values]


def run_rows() -> list[list[str]]:
    """The command line of this process and the versions that produced a report."""
    import numpy
    import pinocchio

    argv = ["rss6", *sys.argv[1:]] if sys.argv and sys.argv[0].endswith("rss6") else ["python", *sys.argv]
    return [["command line", shlex.join(argv)], ["rss6_pin", VERSION], ["Pinocchio", pinocchio.__version__],
            ["NumPy", numpy.__version__], ["Python", platform.python_version()]]


def _anchor(text: str) -> str:
    return re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-") or "section"


@dataclass
class Report:
    """An ordered list of blocks, rendered by :meth:`markdown`, :meth:`html` and :meth:`index_html`."""

    title: str
    blocks: list[tuple[str, object]] = field(default_factory=list)

    def heading(self, text: str, level: int = 2) -> None:
        self.blocks.append(("heading", (level, text)))

    def paragraph(self, text: str) -> None:
        self.blocks.append(("paragraph", text))

    def table(self, header: list[str], rows: list[list[str]], caption: str = "") -> None:
        self.blocks.append(("table", (header, rows, caption)))

    def figure(self, filename: str, caption: str) -> None:
        self.blocks.append(("figure", (filename, caption)))

    def scene(self, filename: str, caption: str) -> None:
        """Embed a standalone scene page of the set (``filename``, e.g. written by ``rss6_pin.viz.viewer``)."""
        self.blocks.append(("scene", (filename, caption)))

    def inputs(self, design: Design, settings: dict, design_caption: str = "The design") -> None:
        """The closing section of every job's report: the design, the job's settings (a JSON record, in designer
        units: :func:`si_rows`) and the run (command line, versions)."""
        self.heading("Inputs")
        self.table(["design parameter", "value", "unit"], design_rows(design), f"{design_caption} (SI in the JSON)")
        if settings:
            self.table(["setting", "value", "unit"], si_rows(settings), "The settings (SI in the JSON)")
        self.table(["run", ""], run_rows(), "The run")

    def markdown(self) -> str:
        out = [f"# {self.title}", ""]
        for kind, content in self.blocks:
            if kind == "heading":
                level, text = content
                out += ["#" * level + " " + text, ""]
            elif kind == "paragraph":
                out += [content, ""]
            elif kind == "table":
                header, rows, caption = content
                if caption:
                    out += [f"*{caption}*", ""]
                out += [markdown_table(header, denoise(rows)), ""]
            elif kind == "scene":
                filename, caption = content
                out += [f"[{caption}]({filename}) (an interactive 3-D scene; open it in a browser)", ""]
            else:
                filename, caption = content
                out += [f"![{caption}]({filename})", "", f"*{caption}*", ""]
        return "\n".join(out)

    def _body(self) -> list[str]:
        esc = html.escape
        out = []
        for kind, content in self.blocks:
            if kind == "heading":
                level, text = content
                out.append(f'<h{level} id="{_anchor(text)}">{esc(text)}</h{level}>')
            elif kind == "paragraph":
                out.append(f"<p>{esc(content)}</p>")
            elif kind == "table":
                header, rows, caption = content
                out.append('<div class="table-wrap"><table>')
                if caption:
                    out.append(f"<caption>{esc(caption)}</caption>")
                out.append("<tr>" + "".join(f"<th>{esc(h)}</th>" for h in header) + "</tr>")
                out += ["<tr>" + "".join(f"<td>{esc(c)}</td>" for c in row) + "</tr>" for row in denoise(rows)]
                out.append("</table></div>")
            elif kind == "scene":
                filename, caption = content
                out.append(f'<figure><iframe class="scene" src="{esc(filename)}" title="{esc(caption)}"></iframe>'
                           f'<figcaption>{esc(caption)} (<a href="{esc(filename)}">open alone</a>)</figcaption>'
                           "</figure>")
            else:
                filename, caption = content
                out.append(f'<figure><img src="{esc(filename)}" alt="{esc(caption)}">'
                           f"<figcaption>{esc(caption)}</figcaption></figure>")
        return out

    def _page(self, title: str, body: list[str]) -> str:
        head = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
                '<meta name="viewport" content="width=device-width, initial-scale=1">',
                f"<title>{html.escape(title)}</title>", f"<style>{_STYLE}</style>", _ERROR_HOOK, "</head><body>"]
        return "\n".join([*head, *body, "</body></html>"]) + "\n"

    def html(self) -> str:
        return self._page(self.title, [f"<h1>{html.escape(self.title)}</h1>", *self._body()])

    def index_html(self, stem: str = "report", other_files: tuple[str, ...] = (), with_html: bool = True) -> str:
        """The report as ``index.html``: a table of contents, the blocks, and links to every file of the set.

        The links are ``stem.md``, ``stem.html`` (unless ``with_html`` is False), ``other_files`` and every figure
        and scene of the report.
        """
        esc = html.escape
        sections = [content[1] for kind, content in self.blocks if kind == "heading" and content[0] == 2]
        toc = "".join(f'<li><a href="#{_anchor(text)}">{esc(text)}</a></li>' for text in sections)
        figures = [c[0] for k, c in self.blocks if k in ("figure", "scene")]
        files = [f"{stem}.md", *([f"{stem}.html"] if with_html else []), *other_files, *figures]
        links = " · ".join(f'<a href="{esc(name)}">{esc(name)}</a>' for name in dict.fromkeys(files))
        nav = f"<nav><h2>Contents</h2><ul>{toc}</ul><p>Files: {links}</p></nav>" if toc else f"<p>Files: {links}</p>"
        return self._page(self.title, [f"<h1>{esc(self.title)}</h1>", nav, *self._body()])

    def files(self, stem: str = "report", other_files: tuple[str, ...] = ()) -> dict[str, str]:
        """``stem.md``, ``stem.html`` and ``index.html`` linking ``other_files`` (name → text), for
        :func:`rss6_pin.files.write_file_set`."""
        return {f"{stem}.md": self.markdown(), f"{stem}.html": self.html(),
                "index.html": self.index_html(stem, other_files)}
