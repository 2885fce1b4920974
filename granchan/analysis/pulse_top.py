"""The peak of a noisy, sampled pulse: a least-squares parabola over its top.

The largest sample of a noisy trace is biased upwards: it is the largest of
several nearly equal samples, each plus noise (with 0.5% white noise and
1 us sampling the largest sample of a 1D-chain pulse overshoots its peak by
about 1%, more for the broader pulses far down the chain, which a fit then
reads as too little attenuation). The parabola through the largest sample
and its two neighbours (:func:`granchan.analysis.find_peaks`) inherits the
same selection bias. Here the peak is the vertex of a parabola fitted by
least squares to every sample of the pulse's top:

1. locate the top on the trace smoothed by a running mean of
   ``SMOOTHING`` samples (so one noisy sample cannot move the window);
2. the window: the samples around that maximum where the smoothed trace is
   within ``TOP_FRACTION`` of it (at least 3 samples);
3. fit f(t) = c0 + c1 (t - t_c) + c2 (t - t_c)^2 to the window; the peak is
   the vertex (t_c - c1 / 2 c2, c0 - c1^2 / 4 c2);
4. centre the window (same width) on that vertex and fit once more, so the
   window is symmetric about the peak whatever the noise did in step 1.

Bias: a pulse top is not a parabola; over the top 10% of a Gaussian-like
pulse the quartic term moves the vertex by about -0.04% of the peak, and the
noise's own contribution (through the nonlinear vertex) is ~sigma^2 / (N
|c2| window^2), below 0.01%. ``benchmarks/peak_bias.py`` measures both on
the simulated 1D-chain and 1-2-1 pulses. Where the window holds 3 samples
(coarse sampling, noise-free synthetic data) this is the 3-point parabola.
"""

from __future__ import annotations

import numpy as np

from granchan.analysis.waves import find_peaks

TOP_FRACTION = 0.1   # the window: where the smoothed pulse is within 10% of its top
SMOOTHING = 5        # samples in the running mean that locates the top


def top_fit_peak(time, trace) -> tuple[float, float]:
    """(peak value, peak time) of one pulse; see the module docstring.

    time: (n,) [s] increasing; trace: (n,) finite samples. Where the top
    cannot be fitted (its smoothed maximum at an end of the record, fewer
    than 3 samples, no maximum in the window's parabola) this is the
    parabola through the largest sample and its neighbours (``find_peaks``).
    """
    time = np.asarray(time, dtype=float)
    trace = np.asarray(trace, dtype=float)
    n = len(trace)
    if n < 3:
        return _three_point(time, trace)
    width = min(SMOOTHING, n if n % 2 else n - 1)  # odd, so the running mean stays centred
    smooth = np.convolve(trace, np.ones(width) / width, mode="same")
    half = width // 2  # the ends of the running mean see fewer samples: do not trust them
    smooth[:half] = trace[:half]
    smooth[n - half:] = trace[n - half:]
    top = int(np.argmax(smooth))
    if top == 0 or top == n - 1:
        return _three_point(time, trace)
    level = smooth[top] - TOP_FRACTION * abs(smooth[top])
    lo, hi = top, top
    while lo > 0 and smooth[lo - 1] >= level:
        lo -= 1
    while hi < n - 1 and smooth[hi + 1] >= level:
        hi += 1
    lo, hi = min(lo, top - 1), max(hi, top + 1)
    vertex = _vertex(time[lo:hi + 1], trace[lo:hi + 1])
    if vertex is None:  # a top too coarsely sampled to fit: the largest sample's parabola
        return _three_point(time, trace)
    radius = 0.5 * (time[hi] - time[lo])
    inside = np.flatnonzero(np.abs(time - vertex[1]) <= radius)
    if len(inside) >= 3:
        again = _vertex(time[inside], trace[inside])
        if again is not None:
            vertex = again
    return vertex


def _three_point(time, trace) -> tuple[float, float]:
    peak, at = find_peaks(time, trace)
    return float(peak), float(at)


def _vertex(time, trace) -> tuple[float, float] | None:
    """Vertex (value, time) of the least-squares parabola, or None if it has no
    maximum inside the samples' span."""
    centre = 0.5 * (time[0] + time[-1])
    span = max(0.5 * (time[-1] - time[0]), np.finfo(float).tiny)
    u = (time - centre) / span  # in [-1, 1]: a well-conditioned fit
    c2, c1, c0 = np.polyfit(u, trace, 2)
    if not c2 < 0.0:
        return None
    at = -c1 / (2.0 * c2)
    if not -1.0 <= at <= 1.0:
        return None
    return float(c0 - c1 * c1 / (4.0 * c2)), float(centre + at * span)


def top_fit_peaks(time, force) -> tuple[np.ndarray, np.ndarray]:
    """:func:`top_fit_peak` of each column: force (Ts, S) -> (peak (S,), time (S,)).

    The signature of :func:`granchan.analysis.find_peaks`, so it can be the
    measured-data reader's ``peak_finder``.
    """
    force = np.asarray(force, dtype=float)
    columns = force[:, None] if force.ndim == 1 else force
    pairs = [top_fit_peak(time, columns[:, s]) for s in range(columns.shape[1])]
    return np.array([p[0] for p in pairs]), np.array([p[1] for p in pairs])
