"""Plasticity study (issue 16): what Thornton's elastic-plastic contacts do to the paper's strikes.

For the 1D chain (configs/chain64-plastic.toml) and the 1-2-1 channel
(configs/hex121-plastic.toml), each at striker speeds :data:`SPEEDS`, the
Thornton run beside the same config with ``contact.normal = "hertz"``:

- the sensors' peak forces, Thornton against Hertz (first :data:`SENSORS`
  sensors, as Fig 8 uses), and the first speed at which the largest change
  passes :data:`ONSET` (the onset of a visible effect on the peaks);
- the channel's Fig 8 exponents at 5 and 10 m/s, fitted as Fig 8 does
  (:func:`granchan.figures.speeds.fig8_points`, :func:`granchan.analysis.power_law_fit`),
  against the paper's (0.1584, 0.1570);
- the share of the striker's energy lost to plastic work by the end.

``python -m granchan.report.plasticity [--report figures/REPORT.md] [--cache DIR]``
writes the section into the report between two marker lines (appended the
first time; ``make plasticity``). Runs go through the run cache.
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from granchan.analysis import power_law_fit, wave_table
from granchan.batch.cache import DEFAULT_CACHE_DIR, RunCache
from granchan.errors import GranchanError
from granchan.figures._cases import SENSOR_POSITIONS, config_dir
from granchan.figures.speeds import fig8_points
from granchan.io.atomic import write_text
from granchan.io.runfile import read_run
from granchan.model.config import load_config
from granchan.model.plastic import yield_velocity

SPEEDS = (0.1, 0.2, 0.3, 0.4, 0.45, 0.55, 1.0, 5.0, 10.0)  # [m/s]: the four, and below
CASES = {"1D chain": "chain64-plastic.toml", "1-2-1 channel": "hex121-plastic.toml"}
PAPER_EXPONENTS = {5.0: 0.1584, 10.0: 0.1570}  # Yang & Sutton (2015), Fig 8
SENSORS = SENSOR_POSITIONS  # the sensors Fig 8 fits
ONSET = 0.01  # a peak force changed by more than 1 %
START, END = "<!-- plasticity: start -->", "<!-- plasticity: end -->"
FIG8_CASE = "1-2-1 channel"  # Fig 8 is the channel's (the chain's power law means nothing here)


@dataclass(frozen=True)
class Pair:
    """One case at one speed: Hertz and Thornton peak forces (S,) [N], Fig 8 exponents,
    the plastic work's share of E0 at the end."""

    speed: float
    hertz_peaks: np.ndarray
    thornton_peaks: np.ndarray
    hertz_exponent: float
    thornton_exponent: float
    plastic_share: float

    @property
    def largest_change(self) -> float:
        """max over the sensors of |F_thornton / F_hertz - 1|."""
        return float(np.max(np.abs(self.thornton_peaks / self.hertz_peaks - 1.0)))


def configs(case: str, speed: float, overrides: Sequence[str] = ()):
    """(hertz, thornton) configs of a case at a striker speed."""
    path = config_dir() / CASES[case]
    stem = path.stem
    base = [*overrides, f"striker.velocity={speed!r}"]
    return (load_config(path, base + ['contact.normal="hertz"'], name=f"{stem}-hertz-v{speed:g}"),
            load_config(path, base, name=f"{stem}-v{speed:g}"))


def plasticity_configs(overrides: Sequence[str] = ()) -> list:
    """Every case at every speed, (Hertz, Thornton) in turn."""
    return [c for case in CASES for v in SPEEDS for c in configs(case, v, overrides)]


def measure(cache: RunCache, overrides: Sequence[str] = ()) -> dict[str, list[Pair]]:
    """Every case at every speed, Hertz and Thornton, simulated in one batch."""
    wanted = [(case, v) for case in CASES for v in SPEEDS]
    paths = iter(cache.ensure(plasticity_configs(overrides)))
    result: dict[str, list[Pair]] = {case: [] for case in CASES}
    for case, speed in wanted:
        hertz, thornton = read_run(next(paths), states=False), read_run(next(paths), states=False)
        count = min(SENSORS, len(wave_table(hertz).peak_force))
        result[case].append(Pair(
            speed, wave_table(hertz).peak_force[:count], wave_table(thornton).peak_force[:count],
            power_law_fit(*fig8_points(hertz)).exponent,
            power_law_fit(*fig8_points(thornton)).exponent,
            float(thornton.energy["plastic_loss"][-1] / thornton.initial_energy)))
    return result


def contact_yield_speed(config) -> float:
    """Thornton's v_y [m/s] of the striker's first (bead-bead, identical) contact."""
    m = config.material
    e_star = m.youngs_modulus / (2.0 * (1.0 - m.poisson_ratio**2))
    return yield_velocity(config.material.yield_pressure, m.radius / 2.0, e_star,
                          config.bead_mass / 2.0)


def section(result: dict[str, list[Pair]], yield_speed: float, yield_pressure: float) -> str:
    """The report's markdown section."""
    lines = [START, "## Beyond elastic impacts: elastic-plastic contacts (Thornton 1997)", "",
             f"Thornton's elastic-perfectly-plastic normal law (docs/plasticity.md) with "
             f"p_y = {yield_pressure / 1e9:g} GPa (1.6 x the ~2 GPa yield strength of "
             "through-hardened AISI 52100; the configs say how sure that is), against the "
             "same runs with Hertz (`configs/chain64-plastic.toml`, "
             "`configs/hex121-plastic.toml`; `make plasticity`). Thornton's yield speed of "
             f"the striker's first contact (two beads, relative speed v): v_y = "
             f"{yield_speed:.3f} m/s.", "",
             f"| case | striker [m/s] | largest peak change (first {SENSORS} sensors) | "
             "plastic work / E0 | Fig 8 n, Hertz | Fig 8 n, Thornton | paper |",
             "|---|---:|---:|---:|---:|---:|---:|"]
    for case, pairs in result.items():
        for p in pairs:
            paper = PAPER_EXPONENTS.get(p.speed)
            fig8 = (f"{p.hertz_exponent:.4f} | {p.thornton_exponent:.4f} | "
                    f"{'' if paper is None else f'{paper:.4f}'}" if case == FIG8_CASE
                    else "- | - | -")
            lines.append(f"| {case} | {p.speed:g} | {100 * p.largest_change:.1f} % | "
                         f"{100 * p.plastic_share:.1f} % | {fig8} |")
    lines.append("")
    for case, pairs in result.items():
        onset = next((p for p in pairs if p.largest_change > ONSET), None)
        where = (f"first changes a peak force by more than {100 * ONSET:g} % at "
                 f"{onset.speed:g} m/s ({100 * onset.largest_change:.2f} %)" if onset is not None
                 else f"changes no peak force by more than {100 * ONSET:g} %")
        lines.append(f"- {case}: plasticity {where} (speeds run: "
                     f"{', '.join(f'{p.speed:g}' for p in pairs)} m/s).")
    for p in result[FIG8_CASE]:
        if p.speed in PAPER_EXPONENTS:
            target = PAPER_EXPONENTS[p.speed]
            closer = abs(p.thornton_exponent - target) < abs(p.hertz_exponent - target)
            lines.append(f"- Fig 8 at {p.speed:g} m/s: Thornton moves n from "
                         f"{p.hertz_exponent:.4f} to {p.thornton_exponent:.4f}, "
                         f"{'towards' if closer else 'away from'} the paper's {target:.4f}.")
    lines += ["", "Limits: no rate dependence, no hardening, the history is forgotten when a "
              "contact opens, and p_y is a data-sheet estimate; docs/plasticity.md.", END]
    return "\n".join(lines) + "\n"


def plasticity_section(cache: RunCache, overrides: Sequence[str] = ()) -> str:
    """Simulate (through ``cache``) and measure the study; its markdown section."""
    result = measure(cache, overrides)
    _, thornton = configs("1D chain", SPEEDS[0], overrides)
    return section(result, contact_yield_speed(thornton),
                   thornton.material.yield_pressure or math.inf)


def splice(report: str, text: str) -> str:
    """``report`` with its plasticity section replaced by ``text`` (appended if absent)."""
    if START in report and END in report:
        head, rest = report.split(START, 1)
        return head + text.rstrip("\n") + rest.split(END, 1)[1]
    return report.rstrip("\n") + "\n\n" + text


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m granchan.report.plasticity [--report PATH] [--cache DIR] [-j N]``."""
    parser = argparse.ArgumentParser(prog="python -m granchan.report.plasticity",
                                     description=__doc__.split("\n")[0])
    parser.add_argument("--report", type=Path, default=Path("figures/REPORT.md"))
    parser.add_argument("--cache", type=Path, default=DEFAULT_CACHE_DIR)
    parser.add_argument("-j", "--jobs", type=int, default=2)
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    args = parser.parse_args(argv)
    try:
        cache = RunCache(args.cache, jobs=args.jobs, progress=False)
        text = plasticity_section(cache, args.set)
        old = args.report.read_text() if args.report.exists() else ""
        write_text(args.report, splice(old, text))
    except GranchanError as exc:
        print(f"granchan: error: {exc}", file=sys.stderr)
        return exc.exit_code
    print(text, end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
