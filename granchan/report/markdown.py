"""The reproduction report as markdown: tables, notes and the conclusion.

:mod:`granchan.report.paper` and :mod:`granchan.report.study` measure; this
module writes what they measured. The conclusion's statements are built from
the numbers (which setting moves which number, and by how much), so the text
says what the tables show and no more. Changes smaller than a tenth of the paper's stated precision
(:data:`NEGLIGIBLE`) count as no change.
"""

from __future__ import annotations

import math
from typing import Mapping, Sequence

from granchan._version import __version__
from granchan.report.paper import (ENERGY_KEYS, EXPONENT_KEYS, NEGLIGIBLE, NUMBERS,
                                   PAPER_NUMBERS, SHARE_TIME, Headline, verdict)
from granchan.report.study import STUDY_SAMPLING, Study, setting_name


def _negligible(key: str) -> float:
    """Changes smaller than this are no change: a tenth of the paper's stated precision."""
    return NEGLIGIBLE * NUMBERS[key].tolerance()


def _closest(study: Study, key: str) -> tuple[float, list[tuple[bool, ...]]]:
    """The smallest |value - paper| of ``key`` over the settings, and the settings within
    a negligible change of it."""
    paper = NUMBERS[key].paper
    distance = {f: abs(study.values[f][key] - paper) for f in study.settings}
    best = min(distance.values())
    return best, [f for f in study.settings if distance[f] <= best + _negligible(key)]


def _describe(settings: list[tuple[bool, ...]], choices) -> str:
    """What a set of settings has in common: "wall_friction=0, damping_mass=bead"."""
    parts = []
    for k, choice in enumerate(choices):
        states = {f[k] for f in settings}
        if len(states) == 1:
            value = choice.alternative if states.pop() else choice.paper
            parts.append(f"{choice.key}={value}")
    return ", ".join(parts) if parts else "any (the choices do not change it)"


def _rms_relative(row: Mapping[str, float], keys: Sequence[str]) -> float:
    """Root mean square of (granchan - paper)/paper over ``keys``."""
    return math.sqrt(sum(((row[k] - NUMBERS[k].paper) / NUMBERS[k].paper) ** 2 for k in keys)
                     / len(keys))


def _rms_absolute(row: Mapping[str, float], keys: Sequence[str]) -> float:
    return math.sqrt(sum((row[k] - NUMBERS[k].paper) ** 2 for k in keys) / len(keys))


def _cell(key: str, value: float) -> str:
    number = NUMBERS[key]
    return f"{number.show(value)} ({number.show_difference(value - number.paper)})"


def _table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    """A markdown table; a "|" inside a cell is escaped."""
    def line(cells):
        return "| " + " | ".join(str(c).replace("|", "\\|") for c in cells) + " |"

    return [line(header), "|" + "---|" * len(header)] + [line(row) for row in rows]


def render_headline(head: Headline) -> list[str]:
    """The headline section (markdown lines)."""
    rows = []
    pairing = min(abs(head.extra["pairing upstream"]), abs(head.extra["pairing downstream"]))
    for number in PAPER_NUMBERS:
        value = head.values[number.key]
        paper = ("~" if number.approximate else "") + number.show(number.paper)
        judged = verdict(number, value)
        if number.key in EXPONENT_KEYS and judged != "agrees" and abs(
                value - number.paper) < pairing:
            judged += "; less than the force-pairing shift (notes)"
        rows.append([number.what, number.where, paper, number.show(value),
                     number.show_difference(value - number.paper), judged])
    lines = ["## The paper's numbers", "",
             "Runs: the paper's configs as committed (`configs/chain64.toml`, the four "
             "`configs/hex121-*.toml` variants, `configs/hex121.toml` at five striker speeds), "
             "every open choice at granchan's default (the paper's reading, listed below).", ""]
    if head.overrides or head.at != SHARE_TIME:
        lines += [f"**Not the paper's set-up**: every run has `{'`, `'.join(head.overrides)}`"
                  f" and the energy shares are taken at {head.at * 1e3:g} ms.", ""]
    lines += _table(["number", "where in the paper", "paper's value", "granchan",
                     "granchan − paper",
                     "verdict"], rows)
    lines += ["", "*Verdict*: \"agrees\" when the difference is within the paper's stated "
              "precision (half a unit of its last digit), or within 10% for the numbers it "
              "gives as approximate (~); otherwise \"differs\", with the relative difference.",
              "", "### How each number is measured", ""]
    lines += [f"- **{n.what}**: {n.definition}." for n in PAPER_NUMBERS if not
              n.key.startswith("exponent_") or n.key == "exponent_0.1"]
    lines += ["  The other four exponents are measured the same way at their striker speed.",
              "", "### Notes", ""]
    stderr = [head.stderr[k] for k in EXPONENT_KEYS]
    worst = max(abs(head.values[k] - NUMBERS[k].paper) for k in EXPONENT_KEYS)
    up, down = head.extra["pairing upstream"], head.extra["pairing downstream"]
    lines.append(f"- Fig 8 exponents: the largest paper-granchan difference is {worst:.4f}. "
                 "The exponent depends on which force is paired with each interval's speed: "
                 f"the upstream sensor's peak force instead of the geometric mean shifts it by "
                 f"up to {up:+.4f}, the downstream sensor's by up to {down:+.4f}. The paper "
                 "does not say which it used, so differences smaller than these shifts do not "
                 "show a disagreement in the model. The fits' standard errors (scatter of the 9 "
                 f"points about the power law) are {min(stderr):.4f} to {max(stderr):.4f}.")
    lines.append(f"- Other readings of the 1D numbers: a straight line through the interior "
                 f"sensors' peaks drops by {head.extra['attenuation_1d_fit']:.1f}% from bead 1 to "
                 f"bead 64; the energy loss when the peak passes bead 61 (the last two-contact "
                 f"sensor) is {head.extra['energy_loss_1d_before_end']:.2f}%.")
    lines.append(f"- The free-end bead of the 1D chain reads {head.extra['free_end_ratio']:.2f} "
                 "of the sensor before it (one contact instead of two); the wave's peak "
                 f"reaches it at {head.extra['end_time_ms']:.3f} ms.")
    sensor1 = ", ".join(f"{k.split(' ', 1)[1]} {v:.0f} N" for k, v in head.extra.items()
                        if k.startswith("sensor1 "))
    lines.append(f"- Peak force at sensor position 1 for the four variants: {sensor1}.")
    parts = {k.split(" ", 1)[1]: v for k, v in head.extra.items() if k.startswith("rotational ")}
    largest = max(parts, key=parts.get)
    lines.append("- What the rotational share is made of, from the run's energy ledger "
                 "('+ Rotational' at 1 ms, % of E0): "
                 + ", ".join(f"{k.replace('_', ' ')} {v:.1f}%" for k, v in parts.items())
                 + f". The largest part is {largest.replace('_', ' ')}: the paper calls the "
                 "whole gap 'rotational energy' (Sec 4.3); in granchan's ledger it is mostly "
                 f"{'energy dissipated by Coulomb sliding' if largest == 'friction_loss' else 'the ' + largest.replace('_', ' ')}.")
    return lines


def render_study(study: Study, head: Headline) -> list[str]:
    """The open-choices section (markdown lines)."""
    choices = study.choices
    paper_row = study.values[tuple(False for _ in choices)]
    lines = ["## The open choices", "",
             "docs/model.md (Contact laws) lists model details the paper's text leaves open. "
             "Each is a config switch; the table gives the paper's reading (granchan's default) and the "
             "alternative studied.", ""]
    lines += _table(["choice (`contact.`)", "what it decides", "paper reading (default)",
                     "alternative"],
                    [[f"`{c.key}`", c.meaning, c.paper, c.alternative] for c in choices])
    lines += ["", f"All {len(study.settings)} combinations were run on the 1D chain (damped), "
              "the four 1-2-1 variants and the full model at the five striker speeds. A choice "
              "is applied only to runs it can change (the damping mass does not enter an "
              "undamped run, the walls' tangential damper not a run without rotational damping, "
              "the Coulomb cap's normal force not a run without axial damping, no wall choice "
              "the wall-less chain), so identical runs are simulated once. The study's 1-2-1 "
              "runs sample sensors every 10 steps (`" + "`, `".join(STUDY_SAMPLING) + "`), "
              "which is why its paper row can differ from the headline in the fifth decimal "
              "of an exponent; the variants run to the shares' time, the full model past its "
              "Fig 8 peaks (0.7-1.6 ms): the longer runs' first steps bit for bit.", "",
              "### One choice at a time", "",
              "Each cell: granchan's value (granchan − paper).", ""]
    singles = [tuple(False for _ in choices)] + [tuple(i == k for i in range(len(choices)))
                                                 for k in range(len(choices))]
    for keys in (ENERGY_KEYS, EXPONENT_KEYS):
        header = ["setting"] + [NUMBERS[k].what.replace("Fig 8 exponent n at ", "n, ")
                                for k in keys]
        header[1:] = [f"{h} (paper {NUMBERS[k].show(NUMBERS[k].paper)})"
                      for h, k in zip(header[1:], keys)]
        rows = [[setting_name(f, choices)] + [_cell(k, study.values[f][k]) for k in keys]
                for f in singles]
        lines += _table(header, rows) + [""]
    lines += ["The 1D numbers depend only on the damping mass (the chain has no walls and no "
              "tangential force). The same runs under the other readings of the 1D numbers "
              "(see the notes above):", ""]
    rows = []
    for f in singles[:2]:
        row = study.values[f]
        rows.append([setting_name(f, choices), f"{row['attenuation_1d']:.1f}%",
                     f"{row['attenuation_1d_fit']:.1f}%", f"{row['energy_loss_1d']:.2f}%",
                     f"{row['energy_loss_1d_before_end']:.2f}%"])
    lines += _table(["setting", "attenuation, bead 61 vs 1 (paper ~10%)",
                     "attenuation, line fit 1-64", "loss at bead 64's peak (paper 21.5%)",
                     "loss at bead 61's peak"], rows) + [""]
    lines += ["### The closest setting for each number", "",
              "Over all combinations; \"closest setting\" names the choices shared by every "
              "combination that reaches the smallest distance (a choice not named does not "
              "matter for that number).", ""]
    rows = []
    for key in ENERGY_KEYS + EXPONENT_KEYS:
        number = NUMBERS[key]
        best, where = _closest(study, key)
        value = study.values[where[0]][key]
        rows.append([number.what, number.show(number.paper), number.show(paper_row[key]),
                     _describe(where, choices), number.show(value),
                     number.show_difference(value - number.paper), verdict(number, value)])
    lines += _table(["number", "paper", "granchan, paper settings", "closest setting",
                     "granchan there", "distance", "verdict there"], rows) + [""]
    ranked = sorted(study.settings, key=lambda f: _rms_relative(study.values[f], ENERGY_KEYS))
    lines += ["### Combinations ranked", "",
              "Ranked by the root-mean-square relative distance over the six energy and force "
              "numbers (each |granchan − paper| / paper, equally weighted: a choice of this "
              "report, not of the paper); the exponents' RMS distance is shown beside it.", ""]
    rows = [[str(i + 1), setting_name(f, choices),
             f"{100 * _rms_relative(study.values[f], ENERGY_KEYS):.1f}%",
             f"{_rms_absolute(study.values[f], EXPONENT_KEYS):.4f}",
             str(sum(verdict(NUMBERS[k], study.values[f][k]) == "agrees"
                     for k in ENERGY_KEYS + EXPONENT_KEYS))]
            for i, f in enumerate(ranked)]
    lines += _table(["rank", "setting", "RMS rel. distance (6 numbers)",
                     "RMS exponent distance", "numbers that agree (of 11)"], rows[:8])
    lines += ["", "<details><summary>Every combination, every number</summary>", ""]
    keys = ENERGY_KEYS + EXPONENT_KEYS
    lines += _table(["setting"] + [k for k in keys],
                    [[setting_name(f, choices)] + [NUMBERS[k].show(study.values[f][k])
                                                   for k in keys] for f in study.settings])
    lines += ["", "</details>", ""]
    lines += ["### Conclusion", ""] + _conclusion(study, ranked, head)
    return lines


def _conclusion(study: Study, ranked, head: Headline) -> list[str]:
    """Statements that follow from the numbers above, and no more."""
    choices = study.choices
    paper = tuple(False for _ in choices)
    base = study.values[paper]
    lines = []
    for k, choice in enumerate(choices):
        flip = tuple(i == k for i in range(len(choices)))
        closer, further = [], []
        for key in ENERGY_KEYS:
            before = abs(base[key] - NUMBERS[key].paper)
            after = abs(study.values[flip][key] - NUMBERS[key].paper)
            change = (f"{NUMBERS[key].what} ({NUMBERS[key].show(base[key])} -> "
                      f"{NUMBERS[key].show(study.values[flip][key])}, paper "
                      f"{NUMBERS[key].show(NUMBERS[key].paper)})")
            if after < before - _negligible(key):
                closer.append(change)
            elif after > before + _negligible(key):
                further.append(change)
        effect = (f"brings closer: {'; '.join(closer) or 'none'}; moves away: "
                  f"{'; '.join(further) or 'none'}")
        lines.append(f"- `{choice.key}` = {choice.alternative} alone {effect}.")
    readings = (("attenuation_1d_fit", "attenuation_1d", "the straight-line drop over beads 1-64"),
                ("energy_loss_1d_before_end", "energy_loss_1d",
                 "the loss when the peak passes bead 61"))
    for key, paper_key, reading in readings:
        target, slack = NUMBERS[paper_key].paper, _negligible(paper_key)
        distance = {f: abs(study.values[f][key] - target) for f in study.settings}
        near = [f for f in study.settings if distance[f] <= min(distance.values()) + slack]
        value = study.values[near[0]][key]
        lines.append(f"- Read as {reading}, the {NUMBERS[paper_key].what[3:]} comes closest "
                     f"with {_describe(near, choices)}: {value:.2f}% (paper {target:g}%, "
                     f"{verdict(NUMBERS[paper_key], value)}).")
    best = ranked[0]
    agree = [NUMBERS[k].what for k in ENERGY_KEYS if verdict(NUMBERS[k], study.values[best][k])
             == "agrees"]
    lines.append(f"- Closest combination overall (RMS relative distance "
                 f"{100 * _rms_relative(study.values[best], ENERGY_KEYS):.1f}%, against "
                 f"{100 * _rms_relative(base, ENERGY_KEYS):.1f}% for the paper's reading): "
                 f"{setting_name(best, choices)}. Numbers that agree there: "
                 f"{'; '.join(agree) or 'none'}.")
    everywhere = [f for f in study.settings if all(
        verdict(NUMBERS[k], study.values[f][k]) == "agrees" for k in ENERGY_KEYS)]
    lines.append("- " + (f"{len(everywhere)} combination(s) bring all six energy and force "
                         "numbers within the paper's precision: "
                         + "; ".join(setting_name(f, choices) for f in everywhere)
                         if everywhere else "No combination brings all six energy and force "
                         "numbers within the paper's precision at once: the open choices "
                         "studied here do not explain every difference."))
    spans = [(min(study.values[f][k] for f in study.settings),
              max(study.values[f][k] for f in study.settings)) for k in EXPONENT_KEYS]
    inside = sum(lo <= NUMBERS[k].paper <= hi for k, (lo, hi) in zip(EXPONENT_KEYS, spans))
    widest = max(hi - lo for lo, hi in spans)
    pairing = max(abs(head.extra["pairing upstream"]), abs(head.extra["pairing downstream"]))
    closest = min(study.settings, key=lambda f: _rms_absolute(study.values[f], EXPONENT_KEYS))
    movers = []
    for k, choice in enumerate(choices):
        flip = tuple(i == k for i in range(len(choices)))
        shift = max(abs(study.values[flip][key] - base[key]) for key in EXPONENT_KEYS)
        if shift > pairing:
            movers.append(f"`{choice.key}` = {choice.alternative} alone (up to {shift:.4f})")
    lines.append(f"- Fig 8 exponents: under the paper's reading they differ from the paper's "
                 f"by {_rms_absolute(base, EXPONENT_KEYS):.4f} (RMS over the five speeds); "
                 f"the closest combination, {setting_name(closest, choices)}, by "
                 f"{_rms_absolute(study.values[closest], EXPONENT_KEYS):.4f}. Across all "
                 f"combinations an exponent varies by up to {widest:.4f} and the paper's value "
                 f"lies inside granchan's range for {inside} of the 5 speeds; the force-pairing "
                 f"choice alone moves them by up to {pairing:.4f}, so "
                 + ("the exponents do not single out a setting." if pairing >= widest else
                    "the exponents can only rule out a choice that moves them by more: "
                    + (", ".join(movers) if movers else "none does alone") + "."))
    return lines


def render(head: Headline, study: Study | None) -> str:
    """The whole report as markdown."""
    lines = ["# Reproduction report: granchan against Yang & Sutton (2015)", "",
             "J. Yang and M. Sutton, *Nonlinear wave propagation in a hexagonally packed "
             "granular channel under rotational dynamics*, Int. J. Solids Struct. (2015), "
             "doi:10.1016/j.ijsolstr.2015.07.017.", "",
             # nothing here may change with the checkout (a code digest would): `make
             # figures` must leave a fresh clone's committed REPORT.md as it was
             f"Written by `make report` (`python -m granchan.report`), granchan {__version__}. "
             "Every granchan value is measured "
             "from a simulation made for this report (through the run cache); only the "
             "'paper' column is taken from the paper's text. The figures are in this folder "
             "(`make figures`; `granchan plot --list`).", ""]
    lines += render_headline(head) + [""]
    if study is not None:
        lines += render_study(study, head)
    return "\n".join(lines).rstrip() + "\n"
