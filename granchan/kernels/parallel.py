"""Threaded force evaluation (numba.prange), identical to :func:`dem.evaluate` bit for bit.

Scatter-adding forces from contacts into particles races between threads,
and reordering the sums changes the round-off. So the threaded evaluation
runs in three phases, each in the serial kernel's order of operations:

1. per contact, in parallel (``prange`` over contacts): geometry and the
   contact law (the same :func:`law.pair_law` / :func:`law.wall_law` the
   serial kernel inlines);
   forces and torques go to a ``force`` row (:data:`N_FORCE` columns), the
   slip, its rate, the Coulomb booking, the ledger rates and the elastic
   energies to a ``ledger`` row (:data:`N_LEDGER` columns), and whether it
   touches to ``active`` (one byte: most candidate contacts of a packing at
   rest do not touch, and the later phases skip them, as the serial loop does,
   without reading their rows);
2. per particle, in parallel: a gather over the particle's contacts through
   a CSR incidence (:func:`incidence`), pair contacts in increasing contact
   index, then wall contacts in increasing index, which is the order in which
   the serial loop adds them, so every force, torque and derivative is the
   serial one exactly;
3. serially: the ledger rates, the elastic energies and the Coulomb-truncation
   bookings (pairs, then walls, in index order), the sensor forces and the
   kinetic energies, summed in the serial order.

Phase 3 is O(P + N) additions over contiguous rows and stays serial: it is
what keeps the ledger bit-identical to the serial kernel (and independent of
the number of threads); it bounds the speed-up (Amdahl), see
docs/integrators.md for measured figures.

The time loops (:mod:`granchan.kernels.rk4`, :mod:`granchan.kernels.verlet`)
call :func:`evaluate` when their ``threaded`` flag is set.
"""

import math
import sys
from collections import namedtuple

import numpy as np
from numba import prange

from granchan.kernels import _jit, dem, law, plastic
from granchan.kernels._jit import jit

# Columns of a contact's force row and ledger row.
FX, FY, TORQUE_I, TORQUE_J = range(4)
N_FORCE = 4
SLIP, BOOKING, SLIP_RATE, RATE_DN, RATE_DT, RATE_DC, RATE_WK, ELASTIC, SPRING, RATE_PL = \
    range(10)
N_LEDGER = 10

# Each particle's contacts: pair_start (N + 1,), pair_contact (2P,) (see incidence),
# wall_start (N + 1,) (see wall_incidence)
Incidence = namedtuple("Incidence", ["pair_start", "pair_contact", "wall_start"])
# Per-contact rows of one threaded evaluation: force (P + Q, N_FORCE),
# ledger (P + Q, N_LEDGER), active (P + Q,) int8
Scratch = namedtuple("Scratch", ["force", "ledger", "active"])


@jit
def incidence(pair_i, pair_j, n):
    """CSR of each particle's pair contacts, in increasing contact index.

    Returns start (n + 1,) and contact (2P,): particle p's contacts are
    contact[start[p]:start[p + 1]].
    """
    start = np.zeros(n + 1, np.int64)
    for c in range(pair_i.shape[0]):
        start[pair_i[c] + 1] += 1
        start[pair_j[c] + 1] += 1
    for p in range(n):
        start[p + 1] += start[p]
    fill = start[:-1].copy()
    contact = np.empty(start[n], np.int64)
    for c in range(pair_i.shape[0]):
        contact[fill[pair_i[c]]] = c
        fill[pair_i[c]] += 1
        contact[fill[pair_j[c]]] = c
        fill[pair_j[c]] += 1
    return start, contact


@jit
def wall_incidence(wall_particle, n):
    """start (n + 1,): particle p's wall contacts are start[p]:start[p + 1].

    The wall list is sorted by (particle, wall) (kernels.neighbors).
    """
    start = np.zeros(n + 1, np.int64)
    for q in range(wall_particle.shape[0]):
        start[wall_particle[q] + 1] += 1
    for p in range(n):
        start[p + 1] += start[p]
    return start


def incidence_of(contacts, n):
    """The :data:`Incidence` of a dem.ContactList over n particles."""
    start, contact = incidence(contacts.pair_i, contacts.pair_j, n)
    return Incidence(start, contact, wall_incidence(contacts.wall_particle, n))


@jit
def new_scratch(contacts, threaded):
    """Scratch rows for :func:`evaluate` (empty when not ``threaded``)."""
    rows = contacts.pair_i.shape[0] + contacts.wall_of.shape[0] if threaded else 0
    return Scratch(np.zeros((rows, N_FORCE)), np.zeros((rows, N_LEDGER)),
                   np.zeros(rows, np.int8))


@jit(inline="always")
def _store(force, flat, c, slip, slip_rate, booked, fx, fy, torque_i, torque_j, r_dn, r_dt,
           r_dc, r_wk, pe, es, r_pl):
    """One touching contact's results into its rows.

    flat: the ledger rows as one vector (see evaluate), row c at N_LEDGER c.
    """
    force[c, FX] = fx
    force[c, FY] = fy
    force[c, TORQUE_I] = torque_i
    force[c, TORQUE_J] = torque_j
    row = N_LEDGER * c
    flat[row + SLIP] = slip
    flat[row + BOOKING] = booked
    flat[row + SLIP_RATE] = slip_rate
    flat[row + RATE_DN] = r_dn
    flat[row + RATE_DT] = r_dt
    flat[row + RATE_DC] = r_dc
    flat[row + RATE_WK] = r_wk
    flat[row + ELASTIC] = pe
    flat[row + SPRING] = es
    flat[row + RATE_PL] = r_pl


@jit(parallel=True)
def evaluate(state, deriv, contacts, bodies, options, truncate, sample, sensing, probe,
             incidence, scratch):
    """:func:`dem.evaluate` on threads, with the same arguments and results bit for bit.

    Extra arguments: incidence (an :data:`Incidence`, see incidence_of) and
    scratch (a :data:`Scratch`, see new_scratch). sensing.sensors lists the
    sensor particles (sensor_slot[sensors[s]] == s).
    """
    # (One function past 80 lines on purpose: splitting its loops into helpers
    # that take arrays makes Numba count references on every call, measured
    # at 15-25% of a small run's step; see kernels/rk4.py.)
    pair_i, pair_j, pair_coef, wall_of, wall_particle, wall_coef = contacts
    radius, mass, inertia, wall_point, wall_normal = bodies
    coulomb_total, exact_arm = options
    force, ledger, active = scratch
    n = radius.shape[0]
    n_pairs = pair_i.shape[0]
    n_wall = wall_of.shape[0]
    plastic = pair_coef.shape[1] > dem.HERTZ_COLUMNS  # Thornton's columns, and histories
    at = dem.layout(n, n_pairs, n_wall, plastic)
    pos, vel, om, pair_slip, wall_slip = at.position, at.velocity, at.omega, at.pair_slip, \
        at.wall_slip
    pair_history, wall_history = at.pair_history, at.wall_history
    # Each contact's slip, truncation booking and slip rate go to its own
    # ledger row (no races); the booking is added to D_c in phase 3, in the
    # serial kernel's order. Phase 1 touches the ledger only through ``flat``:
    # Numba may assume that two array arguments of a parallel loop do not alias.
    flat = ledger.reshape(-1)

    # phase 1: every contact's law, independently
    deepest = 0.0
    for c in prange(n_pairs):
        i = pair_i[c]
        j = pair_j[c]
        touch, overlap, fx, fy, torque_i, torque_j, slip, slip_rate, booked, r_dn, r_dt, \
            r_dc, r_wk, pe, es, history, r_pl = law.pair_law(
                state[pos + 2 * j] - state[pos + 2 * i],
                state[pos + 2 * j + 1] - state[pos + 2 * i + 1],
                state[vel + 2 * i] - state[vel + 2 * j],
                state[vel + 2 * i + 1] - state[vel + 2 * j + 1], state[om + i], state[om + j],
                state[pair_slip + c], state[pair_history + c] if plastic else 0.0, radius[i],
                radius[j], pair_coef[c, 0], pair_coef[c, 1], pair_coef[c, 2], pair_coef[c, 3],
                pair_coef[c, 4], pair_coef[c, 5] if plastic else math.inf,
                pair_coef[c, 6] if plastic else 0.0, pair_coef[c, 7] if plastic else 0.0,
                pair_coef[c, 8] if plastic else 0.0, coulomb_total, exact_arm, truncate, False)
        if plastic:
            deriv[pair_history + c] = 0.0
        if not touch:
            if truncate:
                state[pair_slip + c] = 0.0
                if plastic:
                    state[pair_history + c] = 0.0
            deriv[pair_slip + c] = 0.0
            active[c] = 0
            continue
        active[c] = 1
        state[pair_slip + c] = slip
        if plastic:
            state[pair_history + c] = history
        deriv[pair_slip + c] = slip_rate
        _store(force, flat, c, slip, slip_rate, booked, fx, fy, torque_i, torque_j, r_dn,
               r_dt, r_dc, r_wk, pe, es, r_pl)
        if sample:
            deepest = max(deepest, overlap / min(radius[i], radius[j]))
    for q in prange(n_wall):
        c = n_pairs + q
        i = wall_particle[q]
        w = wall_of[q]
        touch, overlap, fx, fy, torque_i, _, slip, slip_rate, booked, r_dn, r_dt, r_dc, \
            r_wk, pe, es, history, r_pl = law.wall_law(
                state[pos + 2 * i], state[pos + 2 * i + 1], state[vel + 2 * i],
                state[vel + 2 * i + 1], state[om + i], state[wall_slip + q],
                state[wall_history + q] if plastic else 0.0, radius[i], wall_point[w, 0],
                wall_point[w, 1], wall_normal[w, 0], wall_normal[w, 1], wall_coef[q, 0],
                wall_coef[q, 1], wall_coef[q, 2], wall_coef[q, 3], wall_coef[q, 4],
                wall_coef[q, 5] if plastic else math.inf, wall_coef[q, 6] if plastic else 0.0,
                wall_coef[q, 7] if plastic else 0.0, wall_coef[q, 8] if plastic else 0.0,
                coulomb_total, exact_arm, truncate, False)
        if plastic:
            deriv[wall_history + q] = 0.0
        if not touch:
            if truncate:
                state[wall_slip + q] = 0.0
                if plastic:
                    state[wall_history + q] = 0.0
            deriv[wall_slip + q] = 0.0
            active[c] = 0
            continue
        active[c] = 1
        state[wall_slip + q] = slip
        if plastic:
            state[wall_history + q] = history
        deriv[wall_slip + q] = slip_rate
        _store(force, flat, c, slip, slip_rate, booked, fx, fy, torque_i, 0.0, r_dn, r_dt,
               r_dc, r_wk, pe, es, r_pl)
        if sample:
            deepest = max(deepest, overlap / radius[i])

    _gather(state, deriv, at, pair_i, mass, inertia, incidence, force, active)
    _sum_ledger(state, deriv, at, ledger, active)
    if sample:
        _sample_sensors(pair_i, pair_j, sensing, probe.front, probe.back, incidence, force,
                        active)
        dem.store_energy(state, at, mass, inertia, _sum_column(ledger, active, ELASTIC),
                         _sum_column(ledger, active, SPRING), probe.energy)
        probe.worst[0] = deepest


@jit(parallel=True)
def _gather(state, deriv, at, pair_i, mass, inertia, incidence, force, active):
    """Phase 2: per particle, gather its contacts' forces in the serial kernel's order."""
    pair_start, pair_contact, wall_start = incidence
    n_pairs = pair_i.shape[0]
    pos, vel, om = at.position, at.velocity, at.omega
    for p in prange(mass.shape[0]):
        force_x = 0.0
        force_y = 0.0
        torque = 0.0
        for e in range(pair_start[p], pair_start[p + 1]):
            c = pair_contact[e]
            if active[c] == 0:
                continue
            if pair_i[c] == p:
                force_x -= force[c, FX]
                force_y -= force[c, FY]
                torque -= force[c, TORQUE_I]
            else:
                force_x += force[c, FX]
                force_y += force[c, FY]
                torque -= force[c, TORQUE_J]
        for q in range(wall_start[p], wall_start[p + 1]):
            c = n_pairs + q
            if active[c] == 0:
                continue
            force_x -= force[c, FX]
            force_y -= force[c, FY]
            torque -= force[c, TORQUE_I]
        deriv[pos + 2 * p] = state[vel + 2 * p]
        deriv[pos + 2 * p + 1] = state[vel + 2 * p + 1]
        deriv[at.angle + p] = state[om + p]
        deriv[vel + 2 * p] = force_x / mass[p]
        deriv[vel + 2 * p + 1] = force_y / mass[p]
        deriv[om + p] = torque / inertia[p]


@jit
def _sum_ledger(state, deriv, at, ledger, active):
    """Phase 3: ledger rates and Coulomb bookings summed in the serial order."""
    rate_dn = 0.0
    rate_dt = 0.0
    rate_dc = 0.0
    rate_wk = 0.0
    rate_pl = 0.0
    for c in range(active.shape[0]):
        if active[c] == 0:
            continue
        if ledger[c, BOOKING] != 0.0:
            state[at.ledger + dem.FRICTION_LOSS] += ledger[c, BOOKING]
        rate_dn += ledger[c, RATE_DN]
        rate_dt += ledger[c, RATE_DT]
        rate_dc += ledger[c, RATE_DC]
        rate_wk += ledger[c, RATE_WK]
        rate_pl += ledger[c, RATE_PL]
    deriv[at.ledger] = rate_dn
    deriv[at.ledger + 1] = rate_dt
    deriv[at.ledger + 2] = rate_dc
    deriv[at.ledger + 3] = rate_wk
    deriv[at.ledger + 4] = rate_pl


@jit
def _sum_column(ledger, active, column):
    """Sum of one ledger column over the touching contacts, in contact order."""
    total = 0.0
    for c in range(active.shape[0]):
        if active[c] != 0:
            total += ledger[c, column]
    return total


@jit
def _sample_sensors(pair_i, pair_j, sensing, front, back, incidence, force, active):
    """Phase 3: each sensor's x-forces from beads initially ahead / behind it."""
    sensor_slot, x0, sensors = sensing
    pair_start, pair_contact, _ = incidence
    for s in range(sensors.shape[0]):
        p = sensors[s]
        ahead = 0.0
        behind = 0.0
        for e in range(pair_start[p], pair_start[p + 1]):
            c = pair_contact[e]
            if active[c] == 0:
                continue
            if pair_i[c] == p:
                other = pair_j[c]
                if x0[other] > x0[p]:
                    ahead -= force[c, FX]
                elif x0[other] < x0[p]:
                    behind -= force[c, FX]
            else:
                other = pair_i[c]
                if x0[other] > x0[p]:
                    ahead += force[c, FX]
                elif x0[other] < x0[p]:
                    behind += force[c, FX]
        front[sensor_slot[p]] = ahead
        back[sensor_slot[p]] = behind


# these kernels compile in the law: their cache must follow its files
_jit.stamp_with_sources(globals(), dem, law, plastic, _jit, sys.modules[__name__])
