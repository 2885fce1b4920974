"""granchan.kernels.dem: the state layout."""

from granchan.kernels import dem


def test_layout_names_each_block():
    at = dem.layout(3, 4, 2)
    assert (at.position, at.velocity, at.angle, at.omega) == (0, 6, 12, 15)
    assert (at.pair_slip, at.wall_slip, at.pair_history, at.wall_history) == (18, 22, 24, 28)
    assert (at.ledger, at.total) == (30, 35)
