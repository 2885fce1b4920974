"""granchan.kernels.dem: the state layout."""

from granchan.kernels import dem


def test_layout_names_each_block():
    at = dem.layout(3, 4, 2, True)
    assert (at.position, at.velocity, at.angle, at.omega) == (0, 6, 12, 15)
    assert (at.pair_slip, at.wall_slip, at.pair_history, at.wall_history) == (18, 22, 24, 28)
    assert (at.ledger, at.total) == (30, 35)


def test_a_hertz_run_keeps_no_contact_histories():
    at = dem.layout(3, 4, 2, False)
    assert (at.pair_slip, at.wall_slip) == (18, 22)
    assert at.pair_history == at.wall_history == at.ledger == 24 and at.total == 29
    from granchan.model.contact import FRICTION
    assert dem.HERTZ_COLUMNS == FRICTION + 1  # a Hertz row ends at mu
