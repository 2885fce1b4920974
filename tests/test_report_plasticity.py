"""granchan.report.plasticity: the section it writes and how it lands in the report."""

import numpy as np

from granchan.report.plasticity import END, FIG8_CASE, START, Pair, section, splice


def _pair(speed, change, exponent):
    hertz = np.array([100.0, 80.0, 60.0])
    return Pair(speed, hertz, hertz * np.array([1.0, 1.0 - change, 1.0]), 0.1589, exponent, 0.2)


def test_section_names_the_onset_and_the_direction_of_the_exponents():
    result = {"1D chain": [_pair(0.3, 0.0, 0.1), _pair(0.55, 0.02, 0.1)],
              FIG8_CASE: [_pair(1.0, 0.005, 0.16), _pair(5.0, 0.3, 0.1585)]}
    text = section(result, 0.4, 3.2e9)
    assert text.startswith(START) and text.rstrip().endswith(END)
    assert "1D chain: plasticity first changes a peak force by more than 1 % at 0.55 m/s" in text
    assert f"{FIG8_CASE}: plasticity first changes a peak force by more than 1 % at 5 m/s" in text
    assert "towards the paper's 0.1584" in text  # 0.1585 is nearer 0.1584 than 0.1589 is


def test_splice_replaces_its_own_section_and_keeps_the_rest():
    first = splice("# Report\n\ntext\n", f"{START}\nold\n{END}\n")
    assert first == f"# Report\n\ntext\n\n{START}\nold\n{END}\n"
    second = splice(first + "after\n", f"{START}\nnew\n{END}\n")
    assert "old" not in second and "new" in second
    assert second.startswith("# Report") and second.endswith("after\n")
