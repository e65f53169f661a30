"""Figures without a backend: matplotlib's object-oriented API (``matplotlib.figure.Figure``), no pyplot.

A figure made here belongs to no window manager and chooses no backend: it carries its own Agg canvas
(``FigureCanvasAgg(fig)``, matplotlib's way for a web server), so ``savefig`` renders a PNG whatever backend the
session has (headless, Jupyter, a desktop) and no window opens; nothing is set at import or at a call
(``matplotlib.use`` is never called), so densesusp never changes the backend of the program that imports it. To draw into your own axes (a notebook
figure, a subplot of a larger figure) call an analysis object's ``plot(ax)`` instead (docs/api.md).
"""

from __future__ import annotations

from pathlib import Path


def subplots(nrows: int = 1, ncols: int = 1, *, figsize=None, constrained_layout: bool = False, **kwargs):
    """(figure, axes) as ``pyplot.subplots`` returns them, on a Figure that no pyplot state holds."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, constrained_layout=constrained_layout)
    FigureCanvasAgg(fig)
    return fig, fig.subplots(nrows, ncols, **kwargs)


def save(fig, out: str | Path | None, dpi: int):
    """Write ``fig`` as a PNG at ``out`` and return the path; with ``out=None`` return the figure itself."""
    if out is None:
        return fig
    fig.savefig(out, dpi=dpi)
    return out
