"""LAMMPS output of a granchan deck (granchan.io.lammps_deck) -> the arrays of a granchan run.

- ``sensors.dump`` (dump local, every sensor_every steps): rows ``i j fx ft_x ...``
  per touching pair of the sensing group, 1-based atom ids, ``fx`` the normal
  force on i along x (compute pair/local: F_n n with n from j to i) and
  ``ft_x`` the tangential one of each granular instance (pair granular's
  single(), svector[0]). The
  sensor reading is granchan's (docs/model.md): the mean of the magnitudes of
  the summed x-forces from the beads initially ahead and behind.
- ``state.dump`` (dump custom, every output_every steps): id x y vx vy omegaz;
  in 3D id x y z vx vy vz omegax omegay omegaz (the sensing dump alike).
- ``energy.txt`` (fix print): step, translational and rotational kinetic energy.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from granchan.errors import InputError
from granchan.model.geometry import Packing


def _frames(path: Path, count_item: str):
    """Yield (step, rows as a list of str lines, column count) of a LAMMPS text dump."""
    try:
        lines = path.read_text().splitlines()
    except FileNotFoundError:
        raise InputError(f"{path}: no such LAMMPS dump (did the LAMMPS run finish?)") from None
    k = 0
    while k < len(lines):
        if lines[k] != "ITEM: TIMESTEP":
            raise InputError(f"{path}: line {k + 1}: expected 'ITEM: TIMESTEP', got {lines[k]!r}")
        step = int(lines[k + 1])
        if not lines[k + 2].startswith(count_item):
            raise InputError(f"{path}: line {k + 3}: expected {count_item!r}")
        count = int(lines[k + 3])
        start = k + 9  # TIMESTEP, step, NUMBER, n, BOX BOUNDS + 3, ITEM: header
        yield step, lines[start:start + count], len(lines[start - 1].split()) - 2
        k = start + count


def _table(rows: list[str], columns: int) -> np.ndarray:
    if not rows:
        return np.zeros((0, columns))
    return np.array(" ".join(rows).split(), float).reshape(-1, columns)


def dashpot_x_force(i, j, state, packing: Packing, dashpot) -> np.ndarray:
    """x-force [N] on i from j of the dashpot's granular instance of a split law.

    LAMMPS (2021) reports the single() extras of a hybrid's last instance only
    (granchan.io.lammps_deck.ContactModel.parts), so the first one's, a
    linear_nohistory dashpot, is evaluated here as pair granular's single()
    does, from the same end-of-step state. state: {id: (x, y, vx, vy, omega)}
    of the sensing group at the step; dashpot: lammps_deck.dashpot_table().
    """
    types, kn_table, damping, xgammat = dashpot
    si, sj = state[i], state[j]
    if si.shape[1] == 9:
        return _dashpot_x_force3(i, j, si, sj, packing, types, kn_table, damping, xgammat)
    dx, dy = si[:, 0] - sj[:, 0], si[:, 1] - sj[:, 1]
    r = np.hypot(dx, dy)
    nx, ny = dx / r, dy / r
    vx, vy = si[:, 2] - sj[:, 2], si[:, 3] - sj[:, 3]
    ri, rj = packing.radius[i], packing.radius[j]
    mi, mj = packing.mass[i], packing.mass[j]
    rate = vx * nx + vy * ny
    spin = ri * si[:, 4] + rj * sj[:, 4]
    tx, ty = vx - nx * rate + spin * ny, vy - ny * rate - spin * nx
    overlap = ri + rj - r
    kn = kn_table[types[i], types[j]]
    contact_radius = np.sqrt(np.maximum(overlap, 0.0) * ri * rj / (ri + rj))
    prefactor = damping * np.sqrt(mi * mj / (mi + mj) * kn * contact_radius)
    normal = np.maximum(kn * overlap * contact_radius - prefactor * rate, 0.0)
    slip = np.hypot(tx, ty)
    force = xgammat * prefactor * slip
    capped = np.minimum(1e12 * normal, force)  # lammps_deck.UNREACHED_FRICTION
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(slip > 0.0, -capped / slip * tx, 0.0)


def _dashpot_x_force3(i, j, si, sj, packing, types, kn_table, damping, xgammat):
    """dashpot_x_force of 3D states (x, y, z, vx, vy, vz, omegax, omegay, omegaz): pair
    granular's relative tangential velocity v_t - n (n . v) + n x (R_i w_i + R_j w_j)."""
    delta = si[:, 0:3] - sj[:, 0:3]
    r = np.linalg.norm(delta, axis=1)
    n = delta / r[:, None]
    v = si[:, 3:6] - sj[:, 3:6]
    ri, rj = packing.radius[i], packing.radius[j]
    mi, mj = packing.mass[i], packing.mass[j]
    rate = np.sum(v * n, axis=1)
    spin = ri[:, None] * si[:, 6:9] + rj[:, None] * sj[:, 6:9]
    slip_velocity = v - n * rate[:, None] + np.cross(n, spin)
    overlap = ri + rj - r
    kn = kn_table[types[i], types[j]]
    contact_radius = np.sqrt(np.maximum(overlap, 0.0) * ri * rj / (ri + rj))
    prefactor = damping * np.sqrt(mi * mj / (mi + mj) * kn * contact_radius)
    normal = np.maximum(kn * overlap * contact_radius - prefactor * rate, 0.0)
    slip = np.linalg.norm(slip_velocity, axis=1)
    capped = np.minimum(1e12 * normal, xgammat * prefactor * slip)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(slip > 0.0, -capped / slip * slip_velocity[:, 0], 0.0)


def read_sensor_forces(path: Path, packing: Packing, steps: np.ndarray,
                       dashpot=None, sensing_path: Path | None = None) -> np.ndarray:
    """(Ts, S) [N] sensor readings at ``steps`` from the sensor dump (and, for a split
    law, the dashpot's forces from the sensing group's states)."""
    sensors = np.asarray(packing.sensors, np.int64)
    slot = np.full(packing.size, -1, np.int64)
    slot[sensors] = np.arange(sensors.size)
    x0 = packing.position[:, 0]
    row_of = {int(s): r for r, s in enumerate(steps)}
    front = np.zeros((len(steps), sensors.size))
    back = np.zeros_like(front)
    seen = np.zeros(len(steps), bool)
    states = _sensing_states(sensing_path, packing.size, packing.position.shape[1]) \
        if dashpot is not None else None
    for step, rows, columns in _frames(path, "ITEM: NUMBER OF ENTRIES"):
        if step not in row_of:
            continue
        r = row_of[step]
        seen[r] = True
        table = _table(rows, columns)
        if not table.size:
            continue
        i = table[:, 0].astype(np.int64) - 1
        j = table[:, 1].astype(np.int64) - 1
        force = table[:, 2:].sum(axis=1)  # x-force on i from j: normal + tangential part(s)
        if states is not None:
            if step not in states:
                raise InputError(f"{sensing_path}: no frame for step {step}")
            force = force + dashpot_x_force(i, j, states[step], packing, dashpot)
        for a, b, f in ((i, j, force), (j, i, -force)):  # the sensor as i, then as j
            mine = slot[a] >= 0
            ahead = mine & (x0[b] > x0[a])
            behind = mine & (x0[b] < x0[a])
            np.add.at(front[r], slot[a[ahead]], f[ahead])
            np.add.at(back[r], slot[a[behind]], f[behind])
    if not seen.all():
        missing = steps[~seen]
        raise InputError(f"{path}: no frame for step {int(missing[0])} "
                         f"({missing.size} of {len(steps)} sample steps missing)")
    return 0.5 * (np.abs(front) + np.abs(back))


def _sensing_states(path: Path, n: int, dimension: int = 2) -> dict:
    """{step: (N, 5) array of x, y, vx, vy, omega by particle (NaN where not dumped)};
    in 3D (N, 9): x, y, z, vx, vy, vz, omegax, omegay, omegaz."""
    width = 9 if dimension == 3 else 5
    states = {}
    for step, rows, _ in _frames(path, "ITEM: NUMBER OF ATOMS"):
        table = _table(rows, width + 1)
        state = np.full((n, width), np.nan)
        state[table[:, 0].astype(np.int64) - 1] = table[:, 1:]
        states[step] = state
    return states


def read_states(path: Path, n: int, steps: np.ndarray, dimension: int = 2):
    """position (T, N, 2), velocity (T, N, 2), omega (T, N) at ``steps`` from the state dump;
    in 3D (dimension 3) position, velocity and omega (T, N, 3)."""
    d = 3 if dimension == 3 else 2
    position = np.zeros((len(steps), n, d))
    velocity = np.zeros_like(position)
    omega = np.zeros((len(steps), n, 3)) if d == 3 else np.zeros((len(steps), n))
    row_of = {int(s): r for r, s in enumerate(steps)}
    seen = np.zeros(len(steps), bool)
    for step, rows, _ in _frames(path, "ITEM: NUMBER OF ATOMS"):
        if step not in row_of:
            continue
        table = _table(rows, 1 + 3 * d if d == 3 else 6)
        if table.shape[0] != n:
            raise InputError(f"{path}: step {step}: {table.shape[0]} atoms, expected {n}")
        order = table[:, 0].astype(np.int64) - 1
        r = row_of[step]
        seen[r] = True
        position[r, order] = table[:, 1:1 + d]
        velocity[r, order] = table[:, 1 + d:1 + 2 * d]
        omega[r, order] = table[:, 1 + 2 * d:] if d == 3 else table[:, 5]
    if not seen.all():
        raise InputError(f"{path}: no frame for step {int(steps[~seen][0])}")
    return position, velocity, omega


def read_energy(path: Path, steps: np.ndarray, packing: Packing) -> tuple[np.ndarray, np.ndarray]:
    """Translational and rotational kinetic energy (Ts,) [J] at ``steps``.

    fix print writes from the first sample step after 0; step 0 is the
    initial state, whose energies follow from the packing.
    """
    try:
        table = np.loadtxt(path, comments="#", ndmin=2)
    except FileNotFoundError:
        raise InputError(f"{path}: no such LAMMPS energy file") from None
    values = {int(s): (k, r) for s, k, r in table}
    initial = (0.5 * np.sum(packing.mass * np.sum(packing.velocity**2, axis=1)),
               0.5 * np.sum(packing.inertia * np.reshape(packing.omega**2,
                                                         (packing.size, -1)).sum(axis=1)))
    values.setdefault(0, initial)
    missing = [int(s) for s in steps if int(s) not in values]
    if missing:
        raise InputError(f"{path}: no energy for step {missing[0]}")
    kinetic = np.array([values[int(s)][0] for s in steps])
    rotation = np.array([values[int(s)][1] for s in steps])
    return kinetic, rotation
