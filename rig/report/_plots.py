"""The figures of ``rig report`` (matplotlib, Agg), each returned as PNG bytes at a modest DPI so
the self-contained page stays small.  Errors are plotted in um, angles in deg."""

from __future__ import annotations

import numpy as np

from rig.core import COLOURS, figure_png, pyplot

__all__ = ["tip_errors_png", "error_vs_axis_png", "pitch_histogram_png"]


def _panels(n: int, width_in: float, height_in: float):
    """A figure of n panels, at most 3 a row: (figure, the n axes); spare cells are hidden."""
    plt = pyplot()
    cols = min(3, n)
    rows = int(np.ceil(n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(width_in * cols, height_in * rows), squeeze=False)
    for ax in axes.ravel()[n:]:
        ax.axis("off")
    return fig, list(axes.ravel()[:n])


def tip_errors_png(errors_mm: dict[str, list], pin_names: list[str], xz_only: bool = False) -> bytes:
    """Per method a panel of every trial's tip error per pin, x against z, um.

    Parameters
    ----------
    errors_mm : method -> per trial (N, 3) errors in frame R (or (N, 2) x, z for the envelope), mm,
        None for a failed trial
    """
    names = list(errors_mm)
    fig, axes = _panels(len(names), 4.0, 3.8)
    for ax, name in zip(axes, names):
        done = [np.asarray(e, float) for e in errors_mm[name] if e is not None]
        if done:
            e = np.stack(done) * 1e3
            x, z = e[..., 0], e[..., -1]  # z is the last column in (x, y, z) and in (x, z)
            for p, pin in enumerate(pin_names):
                ax.scatter(x[:, p], z[:, p], s=14, color=COLOURS[p % len(COLOURS)], label=pin)
            lim = max(1e-3, float(np.nanmax(np.abs(np.concatenate([x.ravel(), z.ravel()]))))) * 1.15
            ax.set_xlim(-lim, lim)
            ax.set_ylim(-lim, lim)
        ax.axhline(0, color="#999", lw=0.6)
        ax.axvline(0, color="#999", lw=0.6)
        ax.set_aspect("equal")
        ax.set_title(name, fontsize=10)
        ax.set_xlabel("x error (um)", fontsize=8)
        ax.set_ylabel("z error (um)", fontsize=8)
        ax.tick_params(labelsize=7)
    if len(pin_names) <= 10:
        axes[0].legend(fontsize=6, loc="upper left", ncol=2)
    fig.suptitle("tip error per trial and pin, x vs z (um)", fontsize=10)
    fig.tight_layout()
    return figure_png(fig)


def error_vs_axis_png(axis: str, series: dict[str, dict[str, tuple[list, list]]], ylabel: str) -> bytes:
    """One panel per method, the statistic against one override axis, one line per setting of
    the other axes.

    Parameters
    ----------
    series : method -> line label -> (axis values, statistic values); a value None is left out
    """
    methods = list(series)
    fig, axes = _panels(len(methods), 4.4, 3.3)
    for ax, method in zip(axes, methods):
        for i, (label, (xs, ys)) in enumerate(series[method].items()):
            pts = sorted((x, y) for x, y in zip(xs, ys) if y is not None)
            if pts:
                ax.plot(*zip(*pts), marker="o", ms=4, color=COLOURS[i % len(COLOURS)], label=label or None)
        ax.set_title(method, fontsize=10)
        ax.set_xlabel(axis, fontsize=8)
        ax.set_ylabel(ylabel, fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
        if any(series[method]) and len(series[method]) > 1:
            ax.legend(fontsize=6)
    fig.tight_layout()
    return figure_png(fig)


def pitch_histogram_png(pitch_errors_mm, pitch_mm: float, paper_max_mm: float | None, title: str) -> bytes:
    """Histogram of the signed pitch error e = k - pitch, um, with paper 001's max |e| marked."""
    plt = pyplot()
    e = np.asarray(pitch_errors_mm, float) * 1e3
    e = e[np.isfinite(e)]
    fig, ax = plt.subplots(figsize=(5.6, 3.0))
    # symmetric about 0 and wide enough for the paper's max, so histograms of runs compare at a glance
    half = max(float(np.abs(e).max()) if len(e) else 0.0, (paper_max_mm or 0.0) * 1e3, 1e-3) * 1.05
    ax.hist(e, bins=np.linspace(-half, half, 61), color="#4c78a8")
    if paper_max_mm is not None:
        for s in (-1, 1):
            ax.axvline(
                s * paper_max_mm * 1e3,
                color="#d62728",
                ls="--",
                lw=1,
                label="paper 001 max (DP15, hardware)" if s > 0 else None,
            )
        ax.legend(fontsize=7)
    ax.set_xlabel(f"pitch error e = k - {pitch_mm:g} mm (um)", fontsize=8)
    ax.set_ylabel("adjacent pairs", fontsize=8)
    ax.set_title(f"{title} ({len(e)} pairs)", fontsize=9)
    ax.tick_params(labelsize=7)
    fig.tight_layout()
    return figure_png(fig)
