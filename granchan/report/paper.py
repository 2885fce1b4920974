"""The paper's numbers (Yang & Sutton 2015) and how granchan measures them.

Every number the paper states in its text is a :class:`PaperNumber` in
:data:`PAPER_NUMBERS`, with the definition of how it is measured from the
runs of the paper's configs (``configs/*.toml`` as they are):
:func:`headline` measures them all, :func:`measure_cases` the same numbers
for any variant of those configs (the open-choices study,
:mod:`granchan.report.study`, calls it for each setting).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from granchan.analysis import compare_energy, energy_series, power_law_fit, wave_table
from granchan.batch.cache import RunCache
from granchan.figures._cases import SENSOR_POSITIONS, STRIKER_SPEEDS, VARIANTS, case_configs
from granchan.figures.speeds import fig8_points
from granchan.io.runfile import read_run

SHARE_TIME = 1e-3  # [s] the paper's "1 ms point" (Sec 4.3)
NEGLIGIBLE = 0.1  # a change below this fraction of a number's stated precision is no change


@dataclass(frozen=True)
class PaperNumber:
    """A number the paper states. Values in display units: % as percent, N, or bare.

    approximate: the paper says "about"/"~" (agreement is then judged
    within 10% of the value; otherwise within half a unit of its last digit).
    """

    key: str
    what: str
    where: str
    paper: float
    unit: str
    decimals: int
    approximate: bool
    definition: str

    def tolerance(self) -> float:
        if self.approximate:
            return 0.1 * abs(self.paper)
        return 0.5 * 10.0 ** (-self.decimals)

    def show(self, value: float) -> str:
        """``value`` in the paper's precision (one more digit for percentages)."""
        if value is None or not math.isfinite(value):
            return "n/a"
        unit = {"%": "%", "N": " N"}.get(self.unit, "")
        return f"{value:.{self._digits()}f}{unit}"

    def show_difference(self, difference: float) -> str:
        """``difference`` signed, percentages in percentage points."""
        if difference is None or not math.isfinite(difference):
            return "n/a"
        unit = {"%": " pp", "N": " N"}.get(self.unit, "")
        return f"{difference:+.{self._digits()}f}{unit}"

    def _digits(self) -> int:
        return self.decimals + (1 if self.unit == "%" else 0)


def _energy_drop(step: int, key: str, what: str, paper: float, decimals: int,
                 note: str = "") -> PaperNumber:
    """A drop of translational energy at 1 ms from Fig 11's variant ``step`` to the next
    (in :data:`~granchan.figures._cases.VARIANTS` order, as :func:`channel_numbers` takes them)."""
    before, after = list(VARIANTS)[step:step + 2]
    energy = "translational energy" + (" (KE + PE, Eqs 19-20)" if step == 0 else "")
    return PaperNumber(key, what, "Sec 4.3, Fig 11", paper, "%", decimals, False,
                       f"{energy} of '{before}' minus that of '{after}' at 1 ms, over E0{note}")


EXPONENTS = dict(zip(STRIKER_SPEEDS, (0.1596, 0.1591, 0.1592, 0.1584, 0.1570)))

PAPER_NUMBERS: tuple[PaperNumber, ...] = (
    PaperNumber("attenuation_1d", "1D peak-force attenuation over the chain", "Sec 4.1, Fig 3",
                10.0, "%", 0, True,
                "1 - F(last sensor with two contacts, bead 61) / F(sensor 1, bead 1), peak "
                "sensor forces of configs/chain64.toml (the free-end bead 64 has one contact "
                "and reads about half, so it is left out)"),
    PaperNumber("energy_loss_1d", "1D energy loss when the wave reaches the end",
                "Sec 4.1, Fig 4", 21.5, "%", 1, False,
                "1 - (KE + PE)/E0 of configs/chain64.toml at the peak time of the last sensor "
                "(bead 64, the chain's end)"),
    PaperNumber("force_sensor1", "Peak force at sensor position 1", "Sec 4.2, Fig 6", 300.0, "N",
                0, True,
                "peak sensor force at neck bead 1 of the full model "
                "(configs/hex121-rotational-damping.toml), read off the paper's Fig 6"),
    _energy_drop(0, "rotational_share", "Rotational share of the energy at 1 ms", 55.2, 1,
                 " (the shaded gap of Fig 11)"),
    _energy_drop(1, "axial_damping_loss", "Axial-damping loss at 1 ms", 3.34, 2),
    _energy_drop(2, "rotational_damping_loss", "Rotational-damping loss at 1 ms", 22.9, 1),
) + tuple(
    PaperNumber(f"exponent_{v:g}", f"Fig 8 exponent n at {v:g} m/s", "Sec 4.2, Fig 8", n, "", 4,
                False,
                f"V = C F^n fitted (least squares on logs) to the 9 intervals between neck "
                f"sensors 1-10 of the full model struck at {v:g} m/s; each interval's speed "
                "paired with the geometric mean of its end sensors' peak forces")
    for v, n in EXPONENTS.items())

NUMBERS = {number.key: number for number in PAPER_NUMBERS}
ENERGY_KEYS = tuple(k for k in NUMBERS if not k.startswith("exponent_"))
EXPONENT_KEYS = tuple(k for k in NUMBERS if k.startswith("exponent_"))


def chain_numbers(run) -> dict[str, float]:
    """attenuation_1d and energy_loss_1d [%] of a damped 1D chain run."""
    table = wave_table(run)
    interior = table.peak_force[:-1] if len(table.peak_force) > 2 else table.peak_force
    series = energy_series(run)
    end_time = float(np.clip(table.peak_time[-1], series["time"][0], series["time"][-1]))
    translational = float(np.interp(end_time, series["time"], series["translational"]))
    # Alternative readings, reported beside the headline definitions:
    # a straight line through the interior sensors' peaks, bead 1 to bead 64,
    # and the loss when the peak passes the last two-contact sensor.
    line = np.polyfit(table.bead[:len(interior)], interior, 1)
    fitted_drop = 1.0 - np.polyval(line, table.bead[-1]) / np.polyval(line, table.bead[0])
    before_end = float(np.clip(table.peak_time[len(interior) - 1], series["time"][0],
                               series["time"][-1]))
    translational_before = float(np.interp(before_end, series["time"], series["translational"]))
    e0 = float(run.initial_energy)
    return {"attenuation_1d": 100.0 * (1.0 - interior[-1] / interior[0]),
            "energy_loss_1d": 100.0 * (1.0 - translational / e0),
            "attenuation_1d_fit": 100.0 * float(fitted_drop),
            "energy_loss_1d_before_end": 100.0 * (1.0 - translational_before / e0)}


def channel_numbers(variants: Mapping[str, object], at: float = SHARE_TIME) -> dict[str, float]:
    """force_sensor1 [N] and the three energy drops [%] from the four variant runs (in order)."""
    labels = list(variants)
    comparison = compare_energy([variants[k] for k in labels], labels, at=at)
    drops = [100.0 * d["translational"] for d in comparison.differences]
    return {"force_sensor1": float(wave_table(variants[labels[-1]]).peak_force[0]),
            "rotational_share": drops[0], "axial_damping_loss": drops[1],
            "rotational_damping_loss": drops[2]}


def exponent_numbers(speeds: Mapping[str, object]) -> dict[str, tuple[float, float]]:
    """{exponent_<v>: (n, standard error)} of the full model at each striker speed."""
    result = {}
    for speed, run in zip(STRIKER_SPEEDS, speeds.values()):
        fit = power_law_fit(*fig8_points(run))
        result[f"exponent_{speed:g}"] = (fit.exponent, fit.exponent_stderr)
    return result


def pairing_exponents(run, pairing: str) -> float:
    """The Fig 8 exponent with each interval's speed paired with another force.

    pairing: "geometric" (the report's: sqrt(F_k F_k+1)), "upstream" (F_k)
    or "downstream" (F_k+1); sensor positions 1-10.
    """
    table = wave_table(run)
    count = min(SENSOR_POSITIONS, len(table.peak_force))
    force = {"geometric": table.interval_force[:count - 1],
             "upstream": table.peak_force[:count - 1],
             "downstream": table.peak_force[1:count]}[pairing]
    return power_law_fit(force, table.speed[:count - 1]).exponent


def verdict(number: PaperNumber, value: float) -> str:
    """"agrees" within the paper's stated precision, else "differs (higher|lower, +x%)"."""
    difference = value - number.paper
    if abs(difference) <= number.tolerance():
        return "agrees"
    relative = 100.0 * difference / abs(number.paper)
    size = f"{relative:+.0f}%" if abs(relative) >= 1.0 else f"{relative:+.2f}%"
    return f"differs ({'higher' if difference > 0 else 'lower'}, {size})"


# --------------------------------------------------------------------------
# Measuring the numbers on the paper's runs (or variants of them)
# --------------------------------------------------------------------------
# (damped chain, {variant label: ...}, {striker speed label: ...}) of configs or of runs
Cases = tuple


def paper_configs(overrides: Sequence[str] = (), sampling: Sequence[str] = ()) -> Cases:
    """The configs the numbers are measured on: the damped 1D chain (its own sampling),
    the four 1-2-1 variants and the full model at the five striker speeds (``sampling``)."""
    chain = case_configs("chain", overrides)["damped"]
    variants = case_configs("variants", list(overrides) + list(sampling))
    speeds = case_configs("speeds", list(overrides) + list(sampling))
    return chain, variants, speeds


def run_cases(cache: RunCache, cases: Sequence[Cases]) -> list[Cases]:
    """The runs of every ``(chain, variants, speeds)`` of configs, simulated in one batch
    (identical configs once) and each run file read once, without states."""
    everything = [c for chain, variants, speeds in cases
                  for c in (chain, *variants.values(), *speeds.values())]
    paths = iter(cache.ensure(everything))
    runs: dict[Path, object] = {}

    def read(path):
        if path not in runs:
            runs[path] = read_run(path, states=False)
        return runs[path]

    return [(read(next(paths)), {k: read(next(paths)) for k in variants},
             {k: read(next(paths)) for k in speeds}) for _, variants, speeds in cases]


def measure_cases(runs: Cases, at: float = SHARE_TIME) -> tuple[dict[str, float],
                                                                 dict[str, float]]:
    """(values, standard errors of the exponents) of the paper's numbers on ``runs``.

    values: every number of :data:`NUMBERS` in display units, and the
    alternative readings of the 1D numbers (:func:`chain_numbers`).
    """
    chain_run, variant_runs, speed_runs = runs
    values = chain_numbers(chain_run)
    values.update(channel_numbers(variant_runs, at))
    stderr = {}
    for key, (n, err) in exponent_numbers(speed_runs).items():
        values[key], stderr[key] = n, err
    return values, stderr


@dataclass
class Headline:
    """granchan's value of every paper number under the paper's configs."""

    values: dict[str, float]
    stderr: dict[str, float] = field(default_factory=dict)
    extra: dict[str, float] = field(default_factory=dict)
    overrides: tuple[str, ...] = ()
    at: float = SHARE_TIME


def headline(cache: RunCache, overrides: Sequence[str] = (), at: float = SHARE_TIME) -> Headline:
    """Measure the paper's numbers on the configs the figures use (full sampling)."""
    [runs] = run_cases(cache, [paper_configs(overrides)])
    chain_run, variant_runs, speed_runs = runs
    values, stderr = measure_cases(runs, at)
    table = wave_table(chain_run)
    extra = {"free_end_ratio": float(table.peak_force[-1] / table.peak_force[-2]),
             "end_time_ms": float(table.peak_time[-1] * 1e3)}
    extra.update({k: v for k, v in values.items() if k not in NUMBERS})
    for label, run in variant_runs.items():
        extra[f"sensor1 {label}"] = float(wave_table(run).peak_force[0])
    for pairing in ("upstream", "downstream"):
        shifts = [pairing_exponents(run, pairing) - values[f"exponent_{v:g}"]
                  for v, run in zip(STRIKER_SPEEDS, speed_runs.values())]
        extra[f"pairing {pairing}"] = max(shifts, key=abs)
    ledger = energy_series(variant_runs["+ Rotational"])
    e0 = float(variant_runs["+ Rotational"].initial_energy)
    for name in ("rotational_kinetic", "tangential_elastic", "friction_loss"):
        extra[f"rotational {name}"] = 100.0 * float(
            np.interp(at, ledger["time"], ledger[name])) / e0
    return Headline(values, stderr, extra, tuple(overrides), at)
