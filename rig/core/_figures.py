"""Matplotlib figures as PNG bytes, with the Agg backend and the rig's colours."""

from __future__ import annotations

import io

__all__ = ["DPI", "COLOURS", "pyplot", "figure_png"]

DPI = 90


COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf")


def pyplot():
    """``matplotlib.pyplot`` on the Agg backend (no display needed): the one way the rig loads it."""
    import matplotlib  # deferred: half a second to import, and only the commands that plot need it

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # deferred: after the backend is chosen

    return plt


def figure_png(fig, dpi: int = DPI, tight: bool = True) -> bytes:
    """The figure as PNG bytes, cropped to what it draws unless not ``tight``; the figure is closed."""
    plt = pyplot()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight" if tight else None)
    plt.close(fig)
    return buf.getvalue()
