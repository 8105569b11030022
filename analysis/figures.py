"""The one figure back-end of the reports: matplotlib's object-oriented Figure on the Agg canvas, to PNG bytes.

No pyplot and no global backend state, so that figures are drawn the same way in worker processes, tests and
the CLI.  Figures are rendered to bytes in memory and written with the rest of their report as one set
(:func:`rss6_pin.files.write_file_set`).
"""

from __future__ import annotations

import io

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

#: Resolution of every report figure [dots per inch].
DPI = 150


def new_figure(size_in: tuple[float, float], layout: str | None = "constrained") -> Figure:
    """A figure of ``size_in`` (width, height) inches on its own Agg canvas.

    ``layout`` is matplotlib's layout engine ("constrained" by default; None for a figure that sets its own
    margins with ``subplots_adjust``, which is faster when the layout never changes).
    """
    figure = Figure(figsize=size_in, layout=layout)
    FigureCanvasAgg(figure)
    return figure


def png_bytes(figure: Figure) -> bytes:
    """The figure as PNG bytes at :data:`DPI`."""
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=DPI)
    return buffer.getvalue()
