"""``granchan animate``: a movie of a run, to watch the wave travel and the beads roll.

Every saved state of the run (``solver.output_every``) becomes a frame
(or every ``every``-th). Beads are drawn as circles at their saved positions,
coloured by

- ``"force"``: the largest elastic normal force among the bead's bead-bead
  contacts, F = A d_n^1.5 (Eqs 1, 3, 4; A per pair as in
  :mod:`granchan.model.contact`), recomputed from the saved positions. Damping
  and wall forces are not included (a run file keeps states, not forces);
- ``"speed"``: the bead's speed |v| [m/s].

A radius line turns with each bead's rotation angle, so spin is visible.
Walls are drawn as thick grey lines. A 3D run is seen from +z: the beads'
x-y projection, drawn in order of their initial z (the nearest last), the
walls whose normal lies in the x-y plane as lines, no spin lines (a 3D spin
has no angle in the picture's plane). MP4 needs ffmpeg; without it the movie
is written as a GIF (pillow) next to the requested name, and the result says so.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
from matplotlib import animation, colormaps
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import EllipseCollection, LineCollection
from matplotlib.colors import PowerNorm
from matplotlib.figure import Figure
from scipy.spatial import cKDTree

from granchan.model.contact import hertz_coefficient, normal_compliance
from granchan.errors import InputError
from granchan.run import Run

COLOR_BY = ("force", "speed")
SUFFIXES = (".mp4", ".gif")


@dataclass
class Animation:
    """What :func:`animate` wrote: path, number of frames, writer name, and
    ``fallback`` (True when an MP4 was asked for but ffmpeg is missing)."""

    path: Path
    frames: int
    writer: str
    fallback: bool = False


def bead_forces(run: Run, frames: np.ndarray | None = None) -> np.ndarray:
    """(F, N) [N] the largest bead-bead elastic contact force on each particle per frame.

    frames: indices into the saved states (default: all). Contacts are found
    with a k-d tree per frame (pairs closer than the sum of the two largest
    radii), so the cost grows as N log N, not N^2.
    """
    position, radius = _states(run), np.asarray(run.radius, dtype=float)
    frames = np.arange(len(position)) if frames is None else np.asarray(frames)
    compliance = _compliance(run)
    reach = 2.0 * float(radius.max())
    force = np.zeros((len(frames), len(radius)))
    for row, k in enumerate(frames):
        pairs = cKDTree(position[k]).query_pairs(reach, output_type="ndarray")
        if len(pairs) == 0:
            continue
        i, j = pairs[:, 0], pairs[:, 1]
        overlap = radius[i] + radius[j] - np.linalg.norm(position[k, i] - position[k, j], axis=1)
        touching = overlap > 0.0
        i, j, overlap = i[touching], j[touching], overlap[touching]
        r_eff = radius[i] * radius[j] / (radius[i] + radius[j])
        hertz = hertz_coefficient(r_eff, compliance[i] + compliance[j])
        pair_force = hertz * overlap**1.5
        np.maximum.at(force[row], i, pair_force)
        np.maximum.at(force[row], j, pair_force)
    return force


def _states(run: Run) -> np.ndarray:
    position = np.asarray(run.position, dtype=float)
    if position.ndim != 3 or position.shape[0] == 0:
        raise InputError(f"{run.path}: no saved states to animate (/state/position is empty)")
    return position


def _compliance(run: Run) -> np.ndarray:
    """(N,) (1 - nu^2)/E [1/Pa] of every particle, from its own material."""
    return normal_compliance(run.packing.youngs_modulus, run.packing.poisson_ratio)


def _writer(output: Path, fps: int) -> tuple[animation.AbstractMovieWriter, Path, str, bool]:
    suffix = output.suffix.lower()
    if suffix not in SUFFIXES:
        raise InputError(f"-o {output}: expected a .mp4 or .gif file name")
    if suffix == ".mp4":
        if animation.writers.is_available("ffmpeg"):
            return animation.FFMpegWriter(fps=fps), output, "ffmpeg (mp4)", False
        return animation.PillowWriter(fps=fps), output.with_suffix(".gif"), "pillow (gif)", True
    return animation.PillowWriter(fps=fps), output, "pillow (gif)", False


def animate(run: Run, output: str | Path, *, color_by: str = "force", fps: int = 25,
            every: int = 1, dpi: int = 120, width: float = 8.0,
            progress: Callable[[int, int], None] | None = None) -> Animation:
    """Write a movie of ``run`` (read with states) to ``output`` (.mp4 or .gif).

    color_by: "force" or "speed" (module docstring); fps: frames per second;
    every: use every n-th saved state; dpi, width [in]: the frame size (the
    height follows the packing's aspect ratio); progress(frames written, frames)
    after each frame. Returns an :class:`Animation`.
    """
    if color_by not in COLOR_BY:
        raise InputError(f"--color: expected one of {', '.join(COLOR_BY)}, got {color_by!r}")
    if every < 1 or fps < 1 or dpi < 1:
        raise InputError("--every, --fps and --dpi must be whole numbers >= 1")
    position = _states(run)
    radius = np.asarray(run.radius, dtype=float)
    frames = np.arange(0, len(position), every)
    if color_by == "force":
        values, label = bead_forces(run, frames), "largest contact force [N]"
    else:
        values = np.linalg.norm(np.asarray(run.velocity, dtype=float)[frames], axis=-1)
        label = "speed [m/s]"
    angle = np.asarray(run.angle, dtype=float)[frames]
    walls = list(zip(run.packing.wall_point, run.packing.wall_normal))
    solid = position.shape[-1] == 3
    if solid:  # seen from +z, the nearest beads drawn last
        order = np.argsort(position[frames[0], :, 2], kind="stable")
        position, radius, values = position[:, order, :2], radius[order], values[:, order]
        walls = [(p[:2], n[:2]) for p, n in walls if abs(n[2]) < 1e-12]
    writer, path, writer_name, fallback = _writer(Path(output), fps)

    margin = 1.5 * float(radius.max())
    lo = position[frames].min(axis=(0, 1)) - margin
    hi = position[frames].max(axis=(0, 1)) + margin
    height = min(max(width * (hi[1] - lo[1]) / (hi[0] - lo[0]), 1.0), 1.2 * width) + 0.7
    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ax.set_xlim(lo[0] * 1e3, hi[0] * 1e3)
    ax.set_ylim(lo[1] * 1e3, hi[1] * 1e3)
    ax.set_aspect("equal")
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    for point, normal in walls:
        ax.plot(*_wall_segment(point, normal, lo, hi), color="0.45", linewidth=3,
                solid_capstyle="butt")
    # A square-root colour scale: the wave stays visible as it attenuates.
    norm = PowerNorm(0.5, 0.0, max(float(values.max()), 1e-12))
    beads = EllipseCollection(2e3 * radius, 2e3 * radius, np.zeros_like(radius), units="xy",
                              offsets=position[frames[0]] * 1e3, offset_transform=ax.transData,
                              cmap=colormaps["inferno"], norm=norm, edgecolors="0.2",
                              linewidths=0.4)
    beads.set_array(values[0])
    ax.add_collection(beads)
    spins = LineCollection([], colors="white", linewidths=0.9)
    ax.add_collection(spins)
    fig.colorbar(beads, ax=ax, label=label, shrink=0.9, pad=0.01)
    clock = ax.set_title("", fontsize=8, loc="left")
    with writer.saving(fig, str(path), dpi):
        for row, k in enumerate(frames):
            centre = position[k] * 1e3
            tip = centre + 1e3 * radius[:, None] * np.column_stack([np.cos(angle[row]),
                                                                    np.sin(angle[row])])
            beads.set_offsets(centre)
            beads.set_array(values[row])
            if not solid:
                spins.set_segments(np.stack([centre, tip], axis=1))
            clock.set_text(f"t = {run.time[k] * 1e3:.3f} ms")
            writer.grab_frame()
            if progress is not None:
                progress(row + 1, len(frames))
    return Animation(path, len(frames), writer_name, fallback)


def _wall_segment(point, normal, lo, hi):
    """The wall's boundary line clipped to the view box: ([x0, x1], [y0, y1]) in mm."""
    normal = np.asarray(normal, float) / np.linalg.norm(normal)
    along = np.array([-normal[1], normal[0]])
    span = float(np.linalg.norm(hi - lo))
    centre = np.asarray(point, float) + along * np.dot(0.5 * (lo + hi) - point, along)
    ends = np.array([centre - span * along, centre + span * along]) * 1e3
    return ends[:, 0], ends[:, 1]
