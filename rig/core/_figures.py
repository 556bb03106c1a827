"""Matplotlib figures as PNG bytes, with the Agg backend and the rig's colours."""

from __future__ import annotations

import io

__all__ = ["DPI", "COLOURS", "pyplot", "figure_png"]

DPI = 90


COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf")


def pyplot():
    """``matplotlib.pyplot`` on the Agg backend (no display needed): the one way the rig loads it.

    Matplotlib is imported on the first call only (half a second), so that commands that do not
    plot never pay for it.

    Returns
    -------
    module
        ``matplotlib.pyplot``, its backend set to Agg.

    Examples
    --------
    >>> from rig.core import pyplot
    >>> plt = pyplot()
    >>> plt.get_backend().lower()
    'agg'
    """
    import matplotlib  # deferred: half a second to import, and only the commands that plot need it

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # deferred: after the backend is chosen

    return plt


def figure_png(fig, dpi: int = DPI, tight: bool = True) -> bytes:
    """The figure as PNG bytes, cropped to what it draws unless not ``tight``; the figure is closed.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        A figure made with :func:`pyplot`; it is closed afterwards (do not draw on it again).
    dpi : int, optional
        Resolution, dots per inch (default 90).
    tight : bool, optional
        Crop to what the figure draws (``bbox_inches="tight"``); ``False`` keeps the figure's size.

    Returns
    -------
    bytes
        The PNG file's bytes (for :func:`rig.core.write_bytes_atomic` or an HTML report).

    Examples
    --------
    >>> from rig.core import COLOURS, figure_png, pyplot
    >>> fig, ax = pyplot().subplots(figsize=(1.0, 1.0))
    >>> _ = ax.plot([0.0, 1.0], [0.0, 1.0], color=COLOURS[0])
    >>> png = figure_png(fig, dpi=20, tight=False)
    >>> png[1:4]
    b'PNG'
    """
    plt = pyplot()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight" if tight else None)
    plt.close(fig)
    return buf.getvalue()
