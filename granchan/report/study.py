"""The reproduction report (figures/REPORT.md): the paper's numbers against granchan's.

Two parts:

1. Headline: every number Yang & Sutton (2015) state in the text, beside
   granchan's value from the paper's configs (``configs/*.toml`` as they
   are) and the difference. :data:`PAPER_NUMBERS` defines how each number
   is measured from the runs.
2. Open choices (MODEL.md, "Where the paper and its own model may
   disagree"): the text leaves five model details open (:data:`CHOICES`).
   Every combination of them (2^5 = 32) is simulated and each of the
   paper's numbers is re-measured, so the report can say which settings
   bring which number closest, and by how much.

This module measures; :mod:`granchan.report.markdown` writes the tables.
Run it with ``make report`` or ``python -m granchan.report -o figures/REPORT.md``.
Every value comes from a simulation through the run cache
(:mod:`granchan.batch.cache`), so a second run only re-measures.
"""

from __future__ import annotations

import argparse
import itertools
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Mapping, Sequence

import numpy as np

from granchan.analysis import compare_energy, energy_series, power_law_fit, wave_table
from granchan.batch.cache import DEFAULT_CACHE_DIR, RunCache
from granchan.model.config import Config
from granchan.errors import GranchanError
from granchan.figures._cases import SENSOR_POSITIONS, STRIKER_SPEEDS, case_configs
from granchan.figures.speeds import fig8_points
from granchan.io.runfile import read_run
from granchan.io.atomic import write_text

SHARE_TIME = 1e-3  # [s] the paper's "1 ms point" (Sec 4.3)
NEGLIGIBLE = 0.1  # a change below this fraction of a number's stated precision is no change

# The study's 1-2-1 runs sample sensors and the ledger every 10 steps
# (5e-7 s) and keep few states: 213 runs at full sampling would fill ~1.6 GB.
# At dt = 5e-8 s this moves the Fig 8 exponents by < 3e-5 and the energy
# shares by < 1e-4 percentage points (checked against sensor_every = 1).
STUDY_SAMPLING = ("solver.sensor_every=10", "solver.output_every=4000")


# --------------------------------------------------------------------------
# The paper's numbers and how granchan measures them
# --------------------------------------------------------------------------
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
    PaperNumber("rotational_share", "Rotational share of the energy at 1 ms", "Sec 4.3, Fig 11",
                55.2, "%", 1, False,
                "translational energy (KE + PE, Eqs 19-20) of 'Axial only' minus that of "
                "'+ Rotational' at 1 ms, over E0 (the shaded gap of Fig 11)"),
    PaperNumber("axial_damping_loss", "Axial-damping loss at 1 ms", "Sec 4.3, Fig 11", 3.34, "%",
                2, False,
                "translational energy of '+ Rotational' minus that of '+ Axial dissipation' at "
                "1 ms, over E0"),
    PaperNumber("rotational_damping_loss", "Rotational-damping loss at 1 ms", "Sec 4.3, Fig 11",
                22.9, "%", 1, False,
                "translational energy of '+ Axial dissipation' minus that of '+ Rotational "
                "dissipation' at 1 ms, over E0"),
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


# --------------------------------------------------------------------------
# The open choices
# --------------------------------------------------------------------------
@dataclass(frozen=True)
class Choice:
    """A model detail the paper leaves open: the paper's reading and the alternative.

    relevant(config) says whether the alternative can change that config's
    run; where it cannot (e.g. the damping mass in an undamped run), the
    override is not applied, so the cache runs the config once.
    """

    key: str
    paper: str  # short value names, as in setting names: "bead", "friction", "true", ...
    alternative: str
    override: str
    relevant: Callable[[Config], bool]
    meaning: str = ""


def _walls(config: Config) -> bool:
    return config.geometry.kind == "hex-channel" or bool(config.geometry.wall) or (
        config.geometry.end == "wall")


def _damped(config: Config) -> bool:
    return config.contact.axial_damping > 0.0 or (
        config.contact.tangential and config.contact.rotational_damping > 0.0)


CHOICES: tuple[Choice, ...] = (
    Choice("damping_mass", "bead", "effective", 'contact.damping_mass="effective"', _damped,
           "m in Eqs 5/12: 2 m_i m_j/(m_i+m_j) (= m, the bead's) or m_i m_j/(m_i+m_j)"),
    Choice("wall_friction", "friction", "0", "contact.wall_friction=0.0",
           lambda c: c.contact.tangential and _walls(c),
           "bead-wall Coulomb coefficient: the beads' mu = 0.099, or frictionless walls"),
    Choice("wall_tangential_damping", "true", "false", "contact.wall_tangential_damping=false",
           lambda c: c.contact.tangential and _walls(c) and c.contact.rotational_damping > 0,
           "whether bead-wall contacts have the tangential dashpot c_t (Eq 12)"),
    Choice("wall_tangential_stiffness", "paper", "mindlin",
           'contact.wall_tangential_stiffness="mindlin"',
           lambda c: c.contact.tangential and _walls(c),
           "K_w: Eq 16 as printed, or Mindlin's sphere-plane value (2 sqrt(2) times smaller)"),
    Choice("coulomb_normal_force", "total", "elastic", 'contact.coulomb_normal_force="elastic"',
           lambda c: c.contact.tangential and c.contact.axial_damping > 0.0,
           "|F_n| in Eq 11's cap: elastic + damping force, or the elastic part only"),
)


def apply_setting(config: Config, flips: Sequence[bool], choices=CHOICES,
                  extra: Sequence[str] = ()) -> Config:
    """``config`` with the alternative of every flipped choice that is relevant to it."""
    overrides = [choice.override for choice, flip in zip(choices, flips)
                 if flip and choice.relevant(config)]
    overrides += list(extra)
    return config.with_overrides(overrides) if overrides else config


def setting_name(flips: Sequence[bool], choices=CHOICES) -> str:
    """"paper" or the flipped choices, e.g. "damping_mass=effective, wall_friction=0"."""
    parts = [f"{c.key}={c.alternative}" for c, f in zip(choices, flips) if f]
    return ", ".join(parts) if parts else "paper"


@dataclass
class Study:
    """The numbers of every setting. values[setting][key]: display units (see PAPER_NUMBERS)."""

    choices: tuple[Choice, ...]
    settings: list[tuple[bool, ...]]
    values: dict[tuple[bool, ...], dict[str, float]]
    runs: int = 0
    seconds: float = 0.0


def _memo_read():
    """read_run(path, states=False), each file read once."""
    runs: dict[Path, object] = {}

    def read(path):
        if path not in runs:
            runs[path] = read_run(path, states=False)
        return runs[path]

    return read


def measure(cache: RunCache, settings: Sequence[Sequence[bool]], choices=CHOICES,
            overrides: Sequence[str] = (), sampling: Sequence[str] = STUDY_SAMPLING,
            at: float = SHARE_TIME) -> dict[tuple[bool, ...], dict[str, float]]:
    """The paper's numbers (display units) under each setting; runs made in one batch.

    The 1D chain runs keep their configs' sampling (they are few); the 1-2-1
    runs get ``sampling``. Exponents are stored as numbers; their standard
    errors under the key + "_stderr".
    """
    chain = case_configs("chain", overrides)["damped"]
    variants = case_configs("variants", list(overrides) + list(sampling))
    speeds = case_configs("speeds", list(overrides) + list(sampling))
    plan = {}
    for flips in settings:
        flips = tuple(flips)
        plan[flips] = (apply_setting(chain, flips, choices),
                       {k: apply_setting(c, flips, choices) for k, c in variants.items()},
                       {k: apply_setting(c, flips, choices) for k, c in speeds.items()})
    everything = [c for ch, va, sp in plan.values() for c in (ch, *va.values(), *sp.values())]
    paths = iter(cache.ensure(everything))
    read = _memo_read()
    values = {}
    for flips, (ch, va, sp) in plan.items():
        chain_run = read(next(paths))
        variant_runs = {k: read(next(paths)) for k in va}
        speed_runs = {k: read(next(paths)) for k in sp}
        row = chain_numbers(chain_run)
        row.update(channel_numbers(variant_runs, at))
        for key, (n, stderr) in exponent_numbers(speed_runs).items():
            row[key], row[key + "_stderr"] = n, stderr
        values[flips] = row
    return values


def run_study(cache: RunCache, choices=CHOICES, overrides: Sequence[str] = (),
              at: float = SHARE_TIME) -> Study:
    """Every combination of ``choices`` (2^len), measured."""
    settings = list(itertools.product((False, True), repeat=len(choices)))
    start, before = time.perf_counter(), cache.simulated
    values = measure(cache, settings, choices, overrides, at=at)
    return Study(tuple(choices), settings, values, cache.simulated - before,
                 time.perf_counter() - start)


# --------------------------------------------------------------------------
# The report
# --------------------------------------------------------------------------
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
    chain = case_configs("chain", overrides)["damped"]
    variants = case_configs("variants", overrides)
    speeds = case_configs("speeds", overrides)
    paths = iter(cache.ensure([chain, *variants.values(), *speeds.values()]))
    chain_run = read_run(next(paths), states=False)
    variant_runs = {k: read_run(next(paths), states=False) for k in variants}
    speed_runs = {k: read_run(next(paths), states=False) for k in speeds}
    values = chain_numbers(chain_run)
    values.update(channel_numbers(variant_runs, at))
    stderr = {}
    for key, (n, err) in exponent_numbers(speed_runs).items():
        values[key], stderr[key] = n, err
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


def verdict(number: PaperNumber, value: float) -> str:
    """"agrees" within the paper's stated precision, else "differs (higher|lower, +x%)"."""
    difference = value - number.paper
    if abs(difference) <= number.tolerance():
        return "agrees"
    relative = 100.0 * difference / abs(number.paper)
    size = f"{relative:+.0f}%" if abs(relative) >= 1.0 else f"{relative:+.2f}%"
    return f"differs ({'higher' if difference > 0 else 'lower'}, {size})"


def write_report(path: str | Path, cache: RunCache, *, study: bool = True,
                 overrides: Sequence[str] = (), at: float = SHARE_TIME,
                 choices: Sequence[Choice] = CHOICES) -> Path:
    """Measure, render and write the report (atomically); returns the path.

    overrides: ``--set`` items applied to every run (the report then no
    longer shows the paper's set-up; for tests and what-if studies);
    at: the time of the energy shares [s]; choices: the open choices studied.
    """
    from granchan.report.markdown import render  # markdown reads this module's tables

    from granchan.report.wall_friction import measure_wall_friction, render_wall_friction

    head = headline(cache, overrides, at)
    result = run_study(cache, tuple(choices), overrides, at) if study else None
    text = render(head, result)
    if study:
        friction = measure_wall_friction(cache, overrides=overrides, at=at)
        text += "\n" + "\n".join(render_wall_friction(friction))
    return write_text(path, text)


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m granchan.report [-o figures/REPORT.md] [--cache DIR] [--jobs N] [--no-study]``."""
    parser = argparse.ArgumentParser(prog="python -m granchan.report", description=__doc__.split(
        "\n")[0])
    parser.add_argument("-o", "--output", type=Path, default=Path("figures/REPORT.md"))
    parser.add_argument("--cache", type=Path, default=DEFAULT_CACHE_DIR)
    parser.add_argument("-j", "--jobs", type=int, default=2)
    parser.add_argument("--no-study", action="store_true", help="headline table only")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override a key in every run (no longer the paper's set-up)")
    parser.add_argument("-q", "--quiet", action="store_true")
    args = parser.parse_args(argv)
    try:
        cache = RunCache(args.cache, jobs=args.jobs, progress=not args.quiet)
        start = time.perf_counter()
        path = write_report(args.output, cache, study=not args.no_study, overrides=args.set)
    except GranchanError as exc:
        print(f"granchan: error: {exc}", file=sys.stderr)
        return exc.exit_code
    if not args.quiet:
        print(f"wrote {path} in {time.perf_counter() - start:.1f} s "
              f"({cache.simulated} runs simulated, {cache.reused} reused)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
