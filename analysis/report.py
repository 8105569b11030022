"""A small report document written both as Markdown and as a standalone HTML page.

A report is a list of blocks (headings, paragraphs, tables, figures); the two
renderers turn the same list into ``report.md`` and ``report.html``, so the two
never disagree.  Figures are PNG files beside the report, referenced by name.
"""

from __future__ import annotations

import html
from dataclasses import dataclass, field

from ..tables import markdown_table


@dataclass
class Report:
    """An ordered list of blocks, rendered by :meth:`markdown` and :meth:`html`."""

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
                out += [markdown_table(header, rows), ""]
            else:
                filename, caption = content
                out += [f"![{caption}]({filename})", "", f"*{caption}*", ""]
        return "\n".join(out)

    def html(self) -> str:
        esc = html.escape
        out = [
            "<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
            f"<title>{esc(self.title)}</title>",
            "<style>body{font-family:sans-serif;max-width:1100px;margin:2em auto;line-height:1.4}"
            "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #999;padding:3px 8px;"
            "text-align:right}th{background:#eee}img{max-width:100%}figcaption{font-style:italic}</style>",
            "</head><body>", f"<h1>{esc(self.title)}</h1>",
        ]
        for kind, content in self.blocks:
            if kind == "heading":
                level, text = content
                out.append(f"<h{level}>{esc(text)}</h{level}>")
            elif kind == "paragraph":
                out.append(f"<p>{esc(content)}</p>")
            elif kind == "table":
                header, rows, caption = content
                out.append("<table>")
                if caption:
                    out.append(f"<caption>{esc(caption)}</caption>")
                out.append("<tr>" + "".join(f"<th>{esc(h)}</th>" for h in header) + "</tr>")
                out += ["<tr>" + "".join(f"<td>{esc(c)}</td>" for c in row) + "</tr>" for row in rows]
                out.append("</table>")
            else:
                filename, caption = content
                out.append(f'<figure><img src="{esc(filename)}" alt="{esc(caption)}">'
                           f"<figcaption>{esc(caption)}</figcaption></figure>")
        out.append("</body></html>")
        return "\n".join(out) + "\n"

    def files(self, stem: str = "report") -> dict[str, str]:
        """``stem.md`` and ``stem.html`` (name → text), for :func:`rss6_pin.files.write_file_set`."""
        return {f"{stem}.md": self.markdown(), f"{stem}.html": self.html()}

