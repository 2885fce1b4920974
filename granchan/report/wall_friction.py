"""The paper's open question, as a fit: which bead-wall friction reproduces its shares?

The paper does not say what friction coefficient its beads have against the
channel walls (MODEL.md, "Where the paper and its own model may disagree").
The open-choices study (:mod:`granchan.report.study`) tries two values, 0 and
the beads' 0.099. Here the wall friction mu_w is a continuous unknown: the
four 1-2-1 variants are simulated on a grid of mu_w under each reading of
the damping mass (``contact.damping_mass``: "bead" or "effective"), and the
three energy shares at 1 ms (rotational 55.2%, axial damping 3.34%,
rotational damping 22.9%, Sec 4.3) are interpolated along mu_w (monotone
cubic, scipy's PCHIP). Then, per reading:

- per share: the mu_w where it equals the paper's value, and the interval
  of mu_w where it is within the paper's stated precision (half a unit of
  its last digit: +-0.05, +-0.005, +-0.05 percentage points);
- all three at once: the mu_w minimising chi2 = sum ((share - paper) /
  precision)^2, with its Delta chi2 = 1 interval; one value "fits all three"
  if every share is then within its precision (chi2_min <= 3 would be a
  statistical reading; the shares are deterministic, so the precision test
  is the honest one);
- the Fig 6 peak force at sensor position 10 (full model) at that mu_w.

Only variants where the wall friction can act get it (tangential contacts
and walls: not "Axial only"), and the damping mass only where there is
damping, as in the study, so the cache simulates each distinct run once.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
from scipy.interpolate import PchipInterpolator

from granchan.analysis import wave_table
from granchan.batch.cache import RunCache
from granchan.figures._cases import case_configs
from granchan.io.runfile import read_run
from granchan.report.paper import NUMBERS, SHARE_TIME, channel_numbers
from granchan.report.study import CHOICES, STUDY_SAMPLING, until

SHARE_KEYS = ("rotational_share", "axial_damping_loss", "rotational_damping_loss")
DEFAULT_FRICTION = 0.099  # the configs' mu_w: the beads' own mu (the study's paper reading)
# mu_w grid: the shares move fastest below 0.03 (at 0.025 the rotational share is already
# 6 pp past the paper's), so steps of 0.0025 there, coarser up to 0.4.
FRICTIONS = tuple(np.round(np.concatenate([np.arange(0.0, 0.0301, 0.0025),
                                           [0.04, 0.05, 0.075, DEFAULT_FRICTION, 0.1, 0.15,
                                            0.2, 0.3, 0.4]]), 6))
DAMPING_MASSES = ("bead", "effective")
FORCE_POSITION = 10  # Fig 6: the peak force at neck sensor position 10
FINE = 40001         # points of the interpolated curves (a step of 1e-5 in mu_w)


@dataclass
class Estimate:
    """mu_w for one share (or all three) under one damping-mass reading."""

    best: float | None                 # None: no mu_w in the grid gives it
    interval: tuple[float, float] | None
    misfit: dict = field(default_factory=dict)  # key -> share(best) - paper [pp]
    force10: float | None = None       # [N] Fig 6 position 10 at best


@dataclass
class WallFrictionStudy:
    """Shares [%] and the position-10 force [N] along the mu_w grid, and the estimates."""

    frictions: np.ndarray                 # (n,)
    shares: dict                          # mass -> key -> (n,)
    force10: dict                         # mass -> (n,)
    estimates: dict                       # mass -> key or "all" -> Estimate
    runs: int = 0             # simulated for this study (the rest came from the cache)
    seconds: float = 0.0
    distinct: int = 0         # distinct runs the grid needs

    def fits_all(self, mass: str) -> bool:
        """One mu_w puts all three shares within the paper's precision."""
        joint = self.estimates[mass]["all"]
        return joint.best is not None and all(
            abs(joint.misfit[k]) <= NUMBERS[k].tolerance() for k in SHARE_KEYS)


def _setting(config, friction: float, mass: str):
    """``config`` with mu_w and the damping mass, each only where it can act."""
    damping_mass, wall_friction = CHOICES[0], CHOICES[1]
    overrides = {}
    if wall_friction.relevant(config):
        overrides["contact.wall_friction"] = float(friction)
    if damping_mass.relevant(config):
        overrides["contact.damping_mass"] = mass
    return config.with_overrides(overrides) if overrides else config


def wall_friction_plan(frictions: Sequence[float] = FRICTIONS,
                       masses: Sequence[str] = DAMPING_MASSES, overrides: Sequence[str] = (),
                       at: float = SHARE_TIME) -> list:
    """(damping mass, mu_w, the variants' configs) of every grid point."""
    variants = until(case_configs("variants", list(overrides) + list(STUDY_SAMPLING)), at)
    return [(mass, mu, {k: _setting(c, mu, mass) for k, c in variants.items()})
            for mass in masses for mu in frictions]


def measure_wall_friction(cache: RunCache, frictions: Sequence[float] = FRICTIONS,
                          masses: Sequence[str] = DAMPING_MASSES, overrides: Sequence[str] = (),
                          at: float = SHARE_TIME) -> WallFrictionStudy:
    """Simulate the grid (one batch through the cache) and estimate mu_w (module docstring)."""
    start, before = time.perf_counter(), cache.simulated
    plan = wall_friction_plan(frictions, masses, overrides, at)
    ensured = cache.ensure([c for _, _, runs in plan for c in runs.values()])
    paths = iter(ensured)
    read, shares, force10 = {}, {m: {k: [] for k in SHARE_KEYS} for m in masses}, {}
    for mass, mu, runs in plan:
        loaded = {}
        for label in runs:
            path = next(paths)
            if path not in read:
                read[path] = read_run(path, states=False)
            loaded[label] = read[path]
        numbers = channel_numbers(loaded, at)
        for key in SHARE_KEYS:
            shares[mass][key].append(numbers[key])
        peaks = wave_table(loaded[list(loaded)[-1]]).peak_force  # the full model: Fig 6
        force10.setdefault(mass, []).append(float(peaks[FORCE_POSITION - 1])
                                            if len(peaks) >= FORCE_POSITION else np.nan)
    grid = np.asarray(frictions, dtype=float)
    shares = {m: {k: np.array(v) for k, v in by_key.items()} for m, by_key in shares.items()}
    force10 = {m: np.array(v) for m, v in force10.items()}
    estimates = {m: estimate(grid, shares[m], force10[m]) for m in masses}
    return WallFrictionStudy(grid, shares, force10, estimates, cache.simulated - before,
                             time.perf_counter() - start, len(set(ensured)))


def estimate(frictions: np.ndarray, shares: dict, force10: np.ndarray) -> dict:
    """Per share and jointly ("all"): the best mu_w, its interval, misfits, force at 10."""
    fine = np.linspace(frictions[0], frictions[-1], FINE)
    curves = {k: PchipInterpolator(frictions, shares[k])(fine) for k in SHARE_KEYS}
    force = (PchipInterpolator(frictions, force10)(fine) if np.all(np.isfinite(force10))
             else np.full(FINE, np.nan))  # a channel too short for position 10
    scaled = {k: (curves[k] - NUMBERS[k].paper) / NUMBERS[k].tolerance() for k in SHARE_KEYS}
    result = {}
    for key in SHARE_KEYS:
        inside = np.abs(scaled[key]) <= 1.0
        crossing = np.flatnonzero(np.diff(np.sign(scaled[key])) != 0)
        if not len(crossing):
            k = int(np.argmin(np.abs(scaled[key])))
            result[key] = Estimate(None, None, {key: float(curves[key][k]
                                                           - NUMBERS[key].paper)})
            continue
        k = int(crossing[0])
        result[key] = Estimate(float(fine[k]), _interval(fine, inside, k),
                               {key: float(curves[key][k] - NUMBERS[key].paper)},
                               float(force[k]))
    chi2 = sum(scaled[k] ** 2 for k in SHARE_KEYS)
    k = int(np.argmin(chi2))
    result["all"] = Estimate(float(fine[k]), _interval(fine, chi2 - chi2[k] <= 1.0, k),
                             {key: float(curves[key][k] - NUMBERS[key].paper)
                              for key in SHARE_KEYS}, float(force[k]))
    result["all"].misfit["chi2"] = float(chi2[k])
    return result


def _interval(fine: np.ndarray, inside: np.ndarray, k: int) -> tuple[float, float] | None:
    """The contiguous run of ``inside`` around index k, as (lo, hi) mu_w."""
    if not inside[k]:
        return None
    lo, hi = k, k
    while lo > 0 and inside[lo - 1]:
        lo -= 1
    while hi < len(fine) - 1 and inside[hi + 1]:
        hi += 1
    return float(fine[lo]), float(fine[hi])


def render_wall_friction(study: WallFrictionStudy) -> list[str]:
    """The REPORT.md section (markdown lines)."""
    lines = ["## Bead-wall friction as a continuous unknown", "",
             f"The wall friction mu_w was varied from {study.frictions[0]:g} to "
             f"{study.frictions[-1]:g} in {len(study.frictions)} steps under each damping-mass "
             "reading (`contact.damping_mass`), the four 1-2-1 variants simulated at each "
             "(granchan.report.wall_friction), and the three energy shares at 1 ms "
             "interpolated along mu_w. A share 'matches' within the paper's stated precision "
             f"(half a unit of its last digit). {study.distinct} distinct runs.", ""]
    # (no wall time or cache counts: the committed REPORT.md must not change with them)
    header = ["damping mass", "share", "paper", "mu_w reproducing it", "interval (within "
              "precision)", "F at position 10"]
    rows = []
    for mass, estimates in study.estimates.items():
        for key in SHARE_KEYS + ("all",):
            e = estimates[key]
            what = NUMBERS[key].what if key != "all" else "all three (min chi2)"
            paper = NUMBERS[key].show(NUMBERS[key].paper) if key != "all" else "-"
            if e.best is None:
                gap = e.misfit[key]
                rows.append([mass, what, paper, f"none in range (closest misses by "
                             f"{gap:+.3g} pp)", "-", "-"])
                continue
            interval = f"{e.interval[0]:.4f} .. {e.interval[1]:.4f}" if e.interval else "-"
            rows.append([mass, what, paper, f"{e.best:.4f}", interval, _newtons(e.force10)])
    lines += _table(header, rows) + [""]
    for mass, estimates in study.estimates.items():
        joint = estimates["all"]
        misfits = ", ".join(f"{NUMBERS[k].what} {joint.misfit[k]:+.3g} pp" for k in SHARE_KEYS)
        verdict = ("one value fits all three within the paper's precision"
                   if study.fits_all(mass) else "no single value fits all three within the "
                   "paper's precision")
        single = [estimates[k].best for k in SHARE_KEYS if estimates[k].best is not None]
        spread = (f"the shares one at a time ask for mu_w = {min(single):.4f} to "
                  f"{max(single):.4f}" + ("" if len(single) == len(SHARE_KEYS) else
                                          f" ({len(SHARE_KEYS) - len(single)} cannot be "
                                          "reached at all)") if single else
                  "no share is reached in the range")
        lines.append(f"- damping mass \"{mass}\": {verdict}: {spread}; the best compromise "
                     f"mu_w = {joint.best:.4f} leaves {misfits}, and predicts a Fig 6 peak of "
                     f"{_newtons(joint.force10)} at position 10 (full model).")
    if DEFAULT_FRICTION in study.frictions:
        k = int(np.flatnonzero(study.frictions == DEFAULT_FRICTION)[0])
        lines.append(f"- For comparison, at the configs' mu_w = {DEFAULT_FRICTION:g} the Fig 6 "
                     "peak at position 10 is "
                     + " and ".join(f"{_newtons(study.force10[m][k])} ({m})"
                                    for m in study.force10)
                     + ".")
    lines.append("")
    lines += ["Shares [%] along mu_w:", ""]
    header = ["mu_w"] + [f"{m}: {NUMBERS[k].what}" for m in study.shares for k in SHARE_KEYS]
    body = [[f"{mu:g}"] + [f"{study.shares[m][k][i]:.3f}" for m in study.shares
                           for k in SHARE_KEYS] for i, mu in enumerate(study.frictions)]
    return lines + _table(header, body) + [""]


def _newtons(force) -> str:
    return f"{force:.1f} N" if force is not None and np.isfinite(force) else "- (no position 10)"


def _table(header, rows) -> list[str]:
    return (["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
            + ["| " + " | ".join(row) + " |" for row in rows])


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m granchan.report.wall_friction [--cache DIR] [--jobs N]``: print the section."""
    import argparse

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cache", default=None)
    parser.add_argument("-j", "--jobs", type=int, default=2)
    args = parser.parse_args(argv)
    study = measure_wall_friction(RunCache(args.cache, jobs=args.jobs, progress=False))
    print("\n".join(render_wall_friction(study)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
