"""The open choices (MODEL.md, "Where the paper and its own model may disagree").

The paper's text leaves five model details open (:data:`CHOICES`). Every
combination of them (2^5 = 32) is simulated and each of the paper's numbers
(:mod:`granchan.report.paper`) is re-measured, so the report can say which
settings bring which number closest, and by how much.
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass
from typing import Callable, Sequence

from granchan.batch.cache import RunCache
from granchan.model.config import Config
from granchan.report.paper import SHARE_TIME, measure_cases, paper_configs, run_cases

# The study's 1-2-1 runs sample sensors and the ledger every 10 steps
# (5e-7 s) and keep few states: 213 runs at full sampling would fill ~1.6 GB.
# At dt = 5e-8 s this moves the Fig 8 exponents by < 3e-5 and the energy
# shares by < 1e-4 percentage points (checked against sensor_every = 1).
STUDY_SAMPLING = ("solver.sensor_every=10", "solver.output_every=4000")


def until(configs: dict, at: float) -> dict:
    """The four 1-2-1 variants' configs run only to the energy shares' time ``at``: all
    the study reads of them are the shares at ``at`` and peak forces the wave reaches by
    then (sensor 1, Fig 6's position 10), and a run stopped at ``at`` is the longer run's
    first steps bit for bit (tests/test_report.py compares the two)."""
    return {k: c.with_overrides({"solver.duration": float(at)}) for k, c in configs.items()}


# The full model's runs at the five striker speeds give the study only their Fig 8
# exponents: each sensor's peak force and time at positions 1-10, the largest sample of
# its trace. The wave passes position 10 by 1.25, 0.90, 0.79, 0.57 and 0.50 ms (paper
# set-up, 0.1 ... 10 m/s) and no later sample there is larger, so the study runs them
# to these times [s], 27-40% past those peaks, instead of 2 ms: the same samples up to
# there, and so the same exponents (tests/test_report.py compares the 2 ms runs' for
# the paper's setting and the all-alternatives one; all 32 settings' exponents and
# standard errors were compared with the 2 ms runs' when this was introduced: identical).
SPEED_UNTIL = {0.1: 1.6e-3, 0.5: 1.2e-3, 1.0: 1.0e-3, 5.0: 0.8e-3, 10.0: 0.7e-3}


def until_peaks(speeds: dict) -> dict:
    """The five speed runs' configs run only to :data:`SPEED_UNTIL` (never past their own
    duration), a run stopped there being the longer run's first steps bit for bit."""
    return {k: c.with_overrides({"solver.duration": min(
        c.solver.duration, SPEED_UNTIL.get(c.striker.velocity, c.solver.duration))})
        for k, c in speeds.items()}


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


def measure(cache: RunCache, settings: Sequence[Sequence[bool]], choices=CHOICES,
            overrides: Sequence[str] = (), sampling: Sequence[str] = STUDY_SAMPLING,
            at: float = SHARE_TIME) -> dict[tuple[bool, ...], dict[str, float]]:
    """The paper's numbers (display units) under each setting; runs made in one batch.

    The 1D chain runs keep their configs' sampling (they are few); the 1-2-1
    runs get ``sampling``. Exponents are stored as numbers; their standard
    errors under the key + "_stderr".
    """
    settings = [tuple(flips) for flips in settings]
    plan = study_plan(settings, choices, overrides, sampling, at)
    values = {}
    for flips, runs in zip(settings, run_cases(cache, plan)):
        row, stderr = measure_cases(runs, at)
        row.update({key + "_stderr": err for key, err in stderr.items()})
        values[flips] = row
    return values


def study_plan(settings: Sequence[Sequence[bool]], choices=CHOICES,
               overrides: Sequence[str] = (), sampling: Sequence[str] = STUDY_SAMPLING,
               at: float = SHARE_TIME) -> list:
    """(chain, variants, speeds) configs of each setting, as :func:`measure` runs them."""
    chain, variants, speeds = paper_configs(overrides, sampling)
    variants = until(variants, at)
    if not overrides:  # (SPEED_UNTIL was checked on the paper's set-up only)
        speeds = until_peaks(speeds)
    return [(apply_setting(chain, flips, choices),
             {k: apply_setting(c, flips, choices) for k, c in variants.items()},
             {k: apply_setting(c, flips, choices) for k, c in speeds.items()})
            for flips in settings]


def run_study(cache: RunCache, choices=CHOICES, overrides: Sequence[str] = (),
              at: float = SHARE_TIME) -> Study:
    """Every combination of ``choices`` (2^len), measured."""
    settings = list(itertools.product((False, True), repeat=len(choices)))
    start, before = time.perf_counter(), cache.simulated
    values = measure(cache, settings, choices, overrides, at=at)
    return Study(tuple(choices), settings, values, cache.simulated - before,
                 time.perf_counter() - start)
