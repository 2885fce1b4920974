"""The reproduction report (figures/REPORT.md): the paper's numbers against granchan's.

Two parts: the headline (every number Yang & Sutton (2015) state in the
text beside granchan's value, :mod:`granchan.report.paper`) and the open
choices (every combination of the model details the paper leaves open,
:mod:`granchan.report.study`); :mod:`granchan.report.markdown` writes them.
With the study, the sections beyond the paper follow (the bead-wall
friction as a continuous unknown, :mod:`granchan.report.wall_friction`;
elastic-plastic contacts, :mod:`granchan.report.plasticity`).
Run it with ``make report`` or ``python -m granchan.report -o figures/REPORT.md``.
Every value comes from a simulation through the run cache
(:mod:`granchan.batch.cache`), so a second run only re-measures.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Sequence

from granchan.batch.cache import DEFAULT_CACHE_DIR, RunCache
from granchan.errors import GranchanError
from granchan.io.atomic import write_text
from granchan.report.markdown import render
from granchan.report.paper import SHARE_TIME, headline
from granchan.report.plasticity import plasticity_section, splice
from granchan.report.study import CHOICES, Choice, run_study
from granchan.report.wall_friction import measure_wall_friction, render_wall_friction


def write_report(path: str | Path, cache: RunCache, *, study: bool = True,
                 overrides: Sequence[str] = (), at: float = SHARE_TIME,
                 choices: Sequence[Choice] = CHOICES) -> Path:
    """Measure, render and write the report (atomically); returns the path.

    overrides: ``--set`` items applied to every run (the report then no
    longer shows the paper's set-up; for tests and what-if studies);
    at: the time of the energy shares [s]; choices: the open choices studied.
    """
    result = run_study(cache, tuple(choices), overrides, at) if study else None
    if study:  # the studies beyond the paper, each its own section
        friction = measure_wall_friction(cache, overrides=overrides, at=at)
        plastic = plasticity_section(cache, overrides)
    # (the headline, on the figures' runs, last: `make figures` simulates those beside it)
    text = render(headline(cache, overrides, at), result)
    if study:
        text += "\n" + "\n".join(render_wall_friction(friction))
        text = splice(text, plastic)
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
        start = time.perf_counter()
        with RunCache(args.cache, jobs=args.jobs, progress=not args.quiet) as cache:
            path = write_report(args.output, cache, study=not args.no_study,
                                overrides=args.set)
    except GranchanError as exc:
        print(f"granchan: error: {exc}", file=sys.stderr)
        return exc.exit_code
    if not args.quiet:
        print(f"wrote {path} in {time.perf_counter() - start:.1f} s "
              f"({cache.simulated} runs simulated, {cache.reused} reused)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
