"""The paper's Figs 3-13, one function per figure, drawn from simulated runs.

Each figure function takes ``{label: run}`` (runs read from the cache,
:mod:`granchan.batch.cache`) and an optional measured data set, and returns a
:class:`~granchan.figures.result.FigureResult`: the matplotlib figure and
the arrays it plots. :data:`FIGURES` says which runs each figure needs:

    results = make_figures(["fig6"], RunCache())      # simulates what is missing
    results["fig6"].save("figures")                   # figures/fig6.png

Nothing here is hard-coded from the paper: every plotted number comes from a
simulation of the configs in ``configs/`` (:mod:`granchan.figures._cases`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Iterable, Sequence

from granchan.batch.cache import RunCache
from granchan.model.config import Config
from granchan.errors import InputError
from granchan.figures import chain, channel, energy, speeds
from granchan.figures._cases import case_configs
from granchan.figures.result import FORMATS, FigureResult
from granchan.io.measured import Measured
from granchan.io.runfile import read_run


@dataclass(frozen=True)
class FigureSpec:
    """One paper figure: what it shows, which runs it needs, who draws it.

    cases: "chain", "variants" or "speeds" (:func:`granchan.figures._cases.case_configs`);
    labels: the subset of the set's runs it needs (None: all);
    measured: what ``--measured`` adds, or None where the paper shows no experiment.
    """

    name: str
    description: str
    cases: str
    draw: Callable[..., FigureResult]
    labels: tuple[str, ...] | None = None
    measured: str | None = None


FIGURES: dict[str, FigureSpec] = {spec.name: spec for spec in (
    FigureSpec("fig3", "1D chain: force profiles at every third bead (a_n = 6.313e-3); inset: "
               "peak force vs sensor position", "chain", chain.fig3, ("damped",),
               "1D-chain waveforms and peak forces"),
    FigureSpec("fig4", "1D chain: kinetic, potential and total energy, undamped vs damped",
               "chain", chain.fig4),
    FigureSpec("fig5", "1-2-1 channel: force profiles at neck sensors 1-10, four model variants",
               "variants", channel.fig5, measured="1-2-1 waveforms"),
    FigureSpec("fig6", "1-2-1 channel: peak force vs sensor position, four variants",
               "variants", channel.fig6, measured="1-2-1 peak forces (mean, std)"),
    FigureSpec("fig7", "1-2-1 channel: wave speed vs sensor position, four variants",
               "variants", channel.fig7, measured="1-2-1 wave speeds (mean, std)"),
    FigureSpec("fig8", "wave speed vs peak force at striker speeds 0.1-10 m/s, power-law fits",
               "speeds", speeds.fig8, measured="1-2-1 speed vs force (stars)"),
    FigureSpec("fig9", "1-2-1 channel: translational kinetic energy, four variants",
               "variants", energy.fig9),
    FigureSpec("fig10", "1-2-1 channel: potential (normal elastic) energy, four variants",
               "variants", energy.fig10),
    FigureSpec("fig11", "1-2-1 channel: total translational energy, rotational share shaded",
               "variants", energy.fig11),
    FigureSpec("fig12", "translational energy / E0 vs time, five striker speeds",
               "speeds", speeds.fig12),
    FigureSpec("fig13", "rotational energy / E0 vs time, five striker speeds",
               "speeds", speeds.fig13),
)}

__all__ = ["FIGURES", "FORMATS", "FigureResult", "FigureSpec", "figure_configs",
           "draw_figure", "figure_runs", "make_figures", "resolve_names"]


def resolve_names(names: Iterable[str]) -> list[str]:
    """Figure names in paper order; "all" means every figure. InputError for an unknown one."""
    names = list(names)
    if "all" in names:
        return list(FIGURES)
    for name in names:
        if name not in FIGURES:
            raise InputError(f"unknown figure {name!r}; expected one of "
                             + ", ".join(FIGURES) + " or all (granchan plot --list)")
    return [name for name in FIGURES if name in names]


def figure_configs(name: str, overrides: Sequence[str] = ()) -> dict[str, Config]:
    """{label: Config} of the runs figure ``name`` draws, with ``--set`` overrides."""
    spec = FIGURES[resolve_names([name])[0]]
    configs = case_configs(spec.cases, overrides)
    if spec.labels is not None:
        configs = {label: configs[label] for label in spec.labels}
    return configs


def figure_runs(names: Iterable[str], overrides: Sequence[str] = ()) -> list[Config]:
    """Every config the named figures need (duplicates kept; the cache merges them)."""
    return [config for name in resolve_names(names)
            for config in figure_configs(name, overrides).values()]


def draw_figure(name: str, runs: dict, measured: Measured | None = None) -> FigureResult:
    """Draw figure ``name`` from ``{label: run}``; measured only where the paper has data."""
    spec = FIGURES[resolve_names([name])[0]]
    if measured is not None and spec.measured is None:
        raise InputError(f"{name}: --measured: the paper shows no measurements in this figure "
                         "(figures with data: "
                         + ", ".join(n for n, s in FIGURES.items() if s.measured) + ")")
    return spec.draw(runs, measured)


def make_figures(names: Iterable[str], cache: RunCache, overrides: Sequence[str] = (),
                 measured: Measured | None = None) -> dict[str, FigureResult]:
    """Draw several figures; all the runs they need are made first, in one batch.

    Returns {name: FigureResult} in paper order. ``measured`` goes to every
    named figure, so name only figures that show experiments, of one set-up:
    the 1D chain's Fig 3, or the 1-2-1 channel's Figs 5-8.
    """
    names = resolve_names(names)
    if measured is not None:
        without = [n for n in names if FIGURES[n].measured is None]
        if without:
            raise InputError(f"--measured: {', '.join(without)}: the paper shows no "
                             "measurements there (figures with data: "
                             + ", ".join(n for n, s in FIGURES.items() if s.measured) + ")")
        setups = {FIGURES[n].cases == "chain" for n in names}
        if len(setups) > 1:
            raise InputError("--measured: one data set cannot be both the 1D chain's (fig3) "
                             "and the 1-2-1 channel's (fig5-fig8); name the figures it is for")
    configs = {name: figure_configs(name, overrides) for name in names}
    paths = iter(cache.ensure([c for per_figure in configs.values()
                               for c in per_figure.values()]))
    results = {}
    for name in names:
        runs = {label: read_run(next(paths), states=False) for label in configs[name]}
        results[name] = draw_figure(name, runs, measured)
    return results
