"""kind = "hex-packing": a rectangular hexagonal packing, the 1-2-1 channel widened."""

import numpy as np
import pytest

from conftest import STEEL_R, run_text

from granchan.model.config import hex_packing_beads, load_config
from granchan.errors import ConfigError
from granchan.model.geometry import build_packing
from granchan.kernels.neighbors import build_pairs

R = STEEL_R


def packing(rows, columns, extra=""):
    return build_packing(load_config(text=f'[geometry]\nkind = "hex-packing"\nrows = {rows}\n'
                                          f'columns = {columns}\n{extra}'))


def test_two_rows_is_the_hex_channel_bead_for_bead():
    channel = build_packing(load_config(text='[geometry]\nkind = "hex-channel"\nbeads = 36\n'
                                             'end = "wall"'))
    hexp = packing(2, 24, 'end = "wall"')
    for name in ("position", "velocity", "radius", "mass", "wall_point", "wall_normal",
                 "wall_normal_compliance", "sensors"):
        assert np.array_equal(getattr(channel, name), getattr(hexp, name)), name


def _gaps(pk):
    """Surface gaps of every pair (i < j) [m]."""
    pos = pk.position
    dist = np.linalg.norm(pos[:, None] - pos[None], axis=2)
    i, j = np.triu_indices(len(pos), 1)
    return i, j, dist[i, j] - 2 * R


@pytest.mark.parametrize("rows, columns", [(3, 7), (4, 6), (5, 1), (6, 9)])
def test_beads_touch_their_lattice_neighbours_and_the_walls(rows, columns):
    pk = packing(rows, columns)
    assert pk.size == 1 + hex_packing_beads(rows, columns)
    i, j, gap = _gaps(pk)
    assert gap.min() > -1e-12 * R  # nothing overlaps
    touching = np.abs(gap) < 1e-12 * R
    beads = (i > 0) & touching
    # interior beads of a hexagonal packing have six neighbours, none more
    degree = np.bincount(np.concatenate([i[beads], j[beads]]), minlength=pk.size)
    assert degree[1:].max() <= 6
    # the striker touches the centre bead (rows even) or the two centre beads (rows odd)
    assert np.count_nonzero(touching & (i == 0)) == (1 if rows % 2 == 0 else 2)
    # side walls at y = +-rows R touch the wide columns' outer beads
    y = pk.position[1:, 1]
    assert np.allclose(pk.wall_point[:, 1], [rows * R, -rows * R])
    wide_edges = np.count_nonzero(np.isclose(np.abs(y), (rows - 1) * R, rtol=0, atol=1e-12 * R))
    assert wide_edges == 2 * (columns // 2)
    assert np.abs(y).max() <= (rows - 1) * R * (1 + 1e-12)


def test_sensors_are_the_centre_line_beads_in_order():
    for rows in (3, 4):
        pk = packing(rows, 8)
        on_axis = 1 + np.flatnonzero(pk.position[1:, 1] == 0.0)
        assert np.array_equal(pk.sensors, on_axis)
        assert len(pk.sensors) == 4 and np.all(np.diff(pk.position[pk.sensors, 0]) > 0)


def test_cell_list_contacts_equal_brute_force_contacts():
    pk = packing(7, 30)
    skin = 0.1 * R
    pair_i, pair_j = build_pairs(pk.position, pk.radius, skin)
    i, j, gap = _gaps(pk)
    near = gap < skin
    assert set(zip(pair_i.tolist(), pair_j.tolist())) == set(zip(i[near].tolist(),
                                                                 j[near].tolist()))


def test_a_million_bead_packing_builds_in_linear_time():
    pk = packing(200, 5000)  # ~10^6 beads, vectorised: seconds, not minutes
    assert pk.size == 1 + hex_packing_beads(200, 5000) > 990_000
    assert pk.position.shape == (pk.size, 2) and len(pk.sensors) == 2500


@pytest.mark.parametrize("text, message", [
    ('kind = "chain"\nrows = 3', 'geometry.rows: only used with kind = "hex-packing"'),
    ('kind = "hex-packing"\nbeads = 12', 'geometry.beads: not used with kind = "hex-packing"'),
    ('kind = "hex-packing"\nrows = 1', "geometry.rows: expected a value >= 2, got 1"),
    ('kind = "hex-packing"\ncolumns = 0', "geometry.columns: expected a value >= 1, got 0"),
    ('kind = "hex-packing"\nrows = 3\ncolumns = 2\n[sensors]\nbeads = [6]',
     "sensors.beads: bead 6 does not exist; expected numbers 1..5"),
])
def test_hex_packing_config_errors_are_one_line(text, message):
    with pytest.raises(ConfigError, match=message.replace("[", r"\[").replace("(", r"\(")):
        load_config(text="[geometry]\n" + text)


def test_resolved_config_loads_back_equal():
    cfg = load_config(text='[geometry]\nkind = "hex-packing"\nrows = 5\ncolumns = 7')
    assert load_config(text=cfg.toml).resolved == cfg.resolved
    assert cfg.geometry.beads is None and cfg.geometry.rows == 5


def test_wide_packing_is_mirror_symmetric_and_its_ledger_closes():
    result = run_text('[geometry]\nkind = "hex-packing"\nrows = 3\ncolumns = 10\n'
                      '[solver]\ndt = 1e-7\nduration = 3e-4\noutput_every = 3000')
    assert result.complete and result.closure_error < 1e-6
    pos0, pos = result.packing.position, result.position[-1]
    # pair each bead with its mirror image y -> -y
    mirror = np.array([np.flatnonzero((pos0[:, 0] == x) & (pos0[:, 1] == -y))[0]
                       for x, y in pos0])
    moved = pos - pos0
    assert np.abs(moved).max() > 1e-6 * R  # the wave went through
    assert np.allclose(moved[:, 0], moved[mirror, 0], rtol=0, atol=1e-9 * R)
    assert np.allclose(moved[:, 1], -moved[mirror, 1], rtol=0, atol=1e-9 * R)
    assert result.sensor_force[:, 0].max() > 50.0  # N: the first centre bead was loaded
