"""One look for every figure: journal-column size, fonts, the paper's line styles.

Figures are built with matplotlib's object API (``matplotlib.figure.Figure``,
no pyplot, no global backend), so drawing never needs a display and two
figures never share state. Every figure function runs inside
:func:`styled`, which applies :data:`RC` for the duration of the call.

Axes show time in ms, force in N, speed in m/s and energy in mJ; the data a
figure returns stay in SI units.
"""

from __future__ import annotations

import functools

import matplotlib
import numpy as np
from matplotlib.figure import Figure

COLUMN_WIDTH = 3.5  # [in] one column of a two-column journal page
HEIGHT = 2.6  # [in] the usual height of a one-panel figure
DPI = 300  # for raster formats

RC = {
    "font.size": 8.0,
    "axes.labelsize": 8.0,
    "axes.titlesize": 8.0,
    "xtick.labelsize": 7.0,
    "ytick.labelsize": 7.0,
    "legend.fontsize": 6.5,
    "legend.frameon": False,
    "legend.handlelength": 2.6,
    "axes.linewidth": 0.6,
    "xtick.major.width": 0.6,
    "ytick.major.width": 0.6,
    "xtick.direction": "in",
    "ytick.direction": "in",
    "xtick.top": True,
    "ytick.right": True,
    "lines.linewidth": 1.0,
    "lines.markersize": 3.5,
    "figure.dpi": 150,
    "savefig.dpi": DPI,
    "pdf.fonttype": 42,  # embed TrueType: text stays editable in a PDF
    "svg.fonttype": "none",
}

# The paper's four model variants (Figs 5-7, 9-11): names as in its legends
# and the line styles of its Fig 6 (blue solid, red dashed, green dotted,
# gray dash-dot).
VARIANT_STYLE = {
    "Axial only": dict(color="tab:blue", linestyle="-"),
    "+ Rotational": dict(color="tab:red", linestyle="--"),
    "+ Axial dissipation": dict(color="tab:green", linestyle=":", linewidth=1.3),
    "+ Rotational dissipation": dict(color="0.35", linestyle="-."),
}

# Fig 4's colours: kinetic blue, potential red, total green.
ENERGY_COLOR = {"kinetic": "tab:blue", "potential": "tab:red", "total": "tab:green"}

MEASURED_STYLE = dict(color="black", marker="*", linestyle="none", markersize=6,
                      label="Measured", zorder=5)

MS = 1e3  # s -> ms
MJ = 1e3  # J -> mJ


def speed_colors(count: int) -> list:
    """``count`` colours along a perceptually ordered map (slow striker dark). The map stops
    at 0.6 of plasma, where its colours still have a contrast of 3:1 on white (WCAG's
    floor for graphics); its paler end would leave the fastest striker hard to see."""
    cmap = matplotlib.colormaps["plasma"]
    return [cmap(0.6 * k / max(count - 1, 1)) for k in range(count)]


# One marker per striker speed (Fig 8), so the speeds differ without colour.
SPEED_MARKERS = ("o", "s", "^", "D", "v", "P", "X")


def position_colors(count: int) -> list:
    """Colours for sensor positions along the chain (first dark, last light)."""
    cmap = matplotlib.colormaps["plasma"]
    return [cmap(0.85 * k / max(count - 1, 1)) for k in range(count)]


def measured_errorbars(ax, stats, label: str = "Measured") -> None:
    """Measured trial means with their standard deviations (``stats.position``,
    ``.mean``, ``.std``), drawn the same way on every per-sensor figure; ``label``:
    what the data are (``Measured.label``: "Measured" or "Synthetic")."""
    ax.errorbar(stats.position, stats.mean, yerr=stats.std, fmt="o", color="black",
                markersize=3, elinewidth=0.7, capsize=2, label=label)


def new_figure(height: float = HEIGHT, width: float = COLUMN_WIDTH) -> Figure:
    """An empty figure of journal-column width with constrained layout."""
    return Figure(figsize=(width, height), layout="constrained")


def styled(function):
    """Run a figure function under :data:`RC` (artists pick up the style when made)."""

    @functools.wraps(function)
    def wrapper(*args, **kwargs):
        with matplotlib.rc_context(RC):
            return function(*args, **kwargs)

    return wrapper


MAX_POINTS = 4000  # samples per drawn curve; more only bloats vector output


def plotted(count: int, max_points: int = MAX_POINTS) -> np.ndarray:
    """Indices of the samples a curve of ``count`` samples is drawn with.

    Every k-th sample (k >= 1 chosen to keep at most about ``max_points``)
    plus the last, so a curve spans the whole run. A sensor pulse (tens of
    us) spans many strides at the default sampling (dt = 5e-8 s).
    """
    stride = max(1, -(-count // max_points))
    index = np.arange(0, count, stride)
    if count and index[-1] != count - 1:
        index = np.append(index, count - 1)
    return index
