"""Ensemble runs: many configs that share a packing topology, advanced together.

:func:`simulate_many` groups configs by what the ensemble kernel
(:mod:`granchan.kernels.ensemble`) needs them to share: the particles
(radii, masses, inertias, sensors, initial x), the walls, the time step,
duration and sampling, the integrator (``solver.integrator``: RK4 batches run
:func:`granchan.kernels.ensemble.integrate`, velocity-Verlet batches
:func:`~granchan.kernels.ensemble.integrate_verlet`), the normal law (``contact.normal``:
a batch is all Hertz or all Thornton) and the two model switches ``contact.coulomb_normal_force``
and ``contact.torque_arm``; anything that only changes contact coefficients
or the initial state (damping, friction, tangential model, wall stiffness,
yield pressures, striker speed, precompression) may differ. Each group of two or
more configs runs as one batch (with ``threads``, as up to that many batches,
one per thread); the rest (``output.contacts``, a group of one) run through
:func:`granchan.simulation.simulate` as before, and :func:`simulate_many` says so:
one warning line on the ``granchan.ensemble`` logger (:func:`one_by_one_note`;
``granchan sweep`` prints the same line from its plan, granchan.batch.groups).
Thornton members carry each contact's history per lane (updated at step start,
carried over list rebuilds as ``simulate`` carries it) and integrate the plastic
work W_p in the ledger's fifth term. Every result is bit for bit
what ``simulate`` returns for its config (tests/test_simulate_many.py),
``rebuilds`` included: the shared lists are rebuilt whenever a member's own
lists would be, and each member counts (and restarts its half-skin
reference at) only the rebuilds its own motion called for.

Shared candidate lists: the union of every member's own lists, rebuilt for
all when any running member has moved half a skin; each member's slips (and
Thornton histories) are carried over on its own. A member that goes unstable stops alone (its
result says why, as ``simulate``'s would); the others finish.
"""

from __future__ import annotations

import logging
from concurrent.futures import ThreadPoolExecutor
from typing import Sequence

import numba
import numpy as np

from granchan.kernels import dem, ensemble
from granchan.kernels.neighbors import build_pairs, build_wall_contacts, carry_over
from granchan.model.config import Config
from granchan.model.contact import (HERTZ_COLUMNS, N_COEFFICIENTS, pair_coefficients,
                                    wall_coefficients)
from granchan.model.geometry import Packing, build_packing
from granchan.model.precompress import precompress
from granchan.run import Run
from granchan.simulation import (LEDGER_TOLERANCE, OVERLAP_LIMIT, _Contacts, ensemble_supported,
                                 law_options, run_result, simulate)

log = logging.getLogger(__name__)


def simulate_many(configs: Sequence[Config], threads: int = 1, *,
                  say_alone: bool = True) -> list[Run]:
    """One Run per config, in order (see the module docstring).

    say_alone: log (a warning on this module's logger) which configs run one by one
    and why; False where the caller has said so itself (a sweep, from its plan).

    threads: each group is split into up to this many batches (capped at Numba's
    thread count; at multiples of 8 members where each keeps 8, at least 2 members
    each), and the batches of all groups run on that many threads, each batch with
    lists and fields of its own (granchan.kernels.ensemble: one batch shared by two
    threads ran no faster than on one).
    """
    configs = list(configs)
    results: list[Run | None] = [None] * len(configs)
    reasons: list[str | None] = [alone_reason(config) for config in configs]
    groups: dict[tuple, list] = {}
    for index, config in enumerate(configs):
        raw = build_packing(config)
        packing = precompress(raw, config)
        key = group_key(config, packing)
        groups.setdefault(key if key is not None else ("alone", index), []).append(
            (index, config, raw, packing))
    threads = max(1, min(threads, numba.config.NUMBA_NUM_THREADS))
    batches, alone = [], []
    for key, members in groups.items():
        if key[0] == "alone" or len(members) == 1:
            alone.extend(members)
            for index, *_ in members:
                reasons[index] = reasons[index] or ALONE_IN_GROUP
            continue
        bounds = ensemble.chunk_bounds(len(members), min(threads, len(members) // 2))
        batches.extend(members[lo:hi] for lo, hi in zip(bounds[:-1], bounds[1:]))
    note = one_by_one_note(reasons, "configs")
    if note is not None and say_alone:  # no silent fallback: say which, and why
        log.warning("simulate_many: %s", note)
    for index, config, raw, _ in alone:  # (on this thread: it may use Numba's pool)
        results[index] = simulate(config, packing=raw)
    if threads > 1 and len(batches) > 1:
        with ThreadPoolExecutor(min(threads, len(batches))) as pool:
            outcomes = list(pool.map(_run_batch, batches))
    else:
        outcomes = [_run_batch(members) for members in batches]
    for members, runs in zip(batches, outcomes):
        for (index, *_), result in zip(members, runs):
            results[index] = result
    return results


def _run_batch(members: list) -> list[Run]:
    """The Runs of a batch's members, (index, config, raw packing, packing) each; the
    batch is built on the thread that runs it."""
    return _Batch([config for _, config, _, _ in members],
                  [packing for *_, packing in members]).run()


def _aligned(array: np.ndarray) -> np.ndarray:
    """A copy of ``array`` in :func:`granchan.kernels.ensemble.zeros` memory."""
    copy = ensemble.zeros(array.shape)
    copy[...] = array
    return copy


def alone_reason(config: Config) -> str | None:
    """Why ``config`` runs one by one (through :func:`simulate`) whatever else is in the
    batch, in the words a sweep prints; None when the ensemble kernel can run it."""
    if config.solver.integrator not in ENSEMBLE_INTEGRATORS:
        return (f"solver.integrator = {config.solver.integrator} (the ensemble kernel covers "
                f"{', '.join(ENSEMBLE_INTEGRATORS)})")
    if config.resolved["output"].get("contacts", False):
        return "output.contacts = true (the ensemble kernel records no contact lists)"
    if config.geometry.dimension != 2:
        return "geometry.dimension = 3 (the ensemble kernel's lanes are 2D)"
    if not ensemble_supported(config):
        return f"contact.normal = {config.contact.normal} (the ensemble kernel covers hertz, " \
            "thornton)"
    return None


ENSEMBLE_INTEGRATORS = ("rk4", "verlet")  # the ensemble kernel's time loops
ALONE_IN_GROUP = "no other config shares its packing and solver settings (a group of one)"


def one_by_one_note(reasons: Sequence[str | None], what: str = "points") -> str | None:
    """One line saying how many of the configs run one by one and why, e.g. "4 of 16
    points run one by one: solver.integrator = verlet (the ensemble kernel covers RK4)";
    ``reasons`` holds each config's reason (None: it runs in a batch). None when all batch."""
    alone = [r for r in reasons if r is not None]
    if not alone:
        return None
    counts: dict[str, int] = {}
    for reason in alone:
        counts[reason] = counts.get(reason, 0) + 1
    why = "; ".join(reason if len(counts) == 1 else f"{count} {reason}"
                    for reason, count in counts.items())
    return f"{len(alone)} of {len(reasons)} {what} run one by one: {why}"


def group_key(config: Config, packing: Packing) -> tuple | None:
    """What members of one batch must share (None: this config runs alone,
    :func:`alone_reason` says why). A batch is all Hertz or all Thornton: a Hertz batch
    compiles and runs the Hertz-only law (granchan.kernels.lane_law)."""
    solver = config.solver
    if alone_reason(config) is not None:
        return None
    arrays = [packing.radius, packing.mass, packing.inertia, packing.wall_point,
              packing.wall_normal, np.asarray(packing.sensors), packing.position[:, 0]]
    if packing.wall_passes_striker is not None:
        arrays.append(np.asarray(packing.wall_passes_striker))
    shapes = tuple(a.shape for a in arrays)
    return ("batch", solver.integrator, config.contact.normal, solver.dt,
            int(round(solver.duration / solver.dt)), solver.sensor_every, solver.output_every,
            tuple(law_options(config)), shapes,
            b"".join(np.ascontiguousarray(a).tobytes() for a in arrays))


class _Batch:
    """One group's lanes: their shared lists, fields, outputs and the time loop."""

    def __init__(self, configs: list[Config], packings: list[Packing]):
        self.configs, self.packings = configs, packings
        self.contacts = [_Contacts(p, c) for p, c in zip(packings, configs)]
        first, solver = packings[0], configs[0].solver
        self.n, self.width = first.size, len(configs)
        self.total_steps = int(round(solver.duration / solver.dt))
        self.schedule = dem.Schedule(solver.dt, self.total_steps, self.total_steps,
                                     solver.sensor_every, solver.output_every,
                                     (0.5 * self.contacts[0].skin) ** 2, OVERLAP_LIMIT,
                                     LEDGER_TOLERANCE, 0, 0)  # rows from 0: whole-run outputs
        sensors = np.asarray(first.sensors)
        self.sensor_slot = np.full(self.n, -1, np.int64)
        self.sensor_slot[sensors] = np.arange(len(sensors))
        self.n_sensors = len(sensors)
        n, width = self.n, self.width
        n_samples = self.total_steps // solver.sensor_every + 1
        n_states = self.total_steps // solver.output_every + 1
        zeros = ensemble.zeros  # (on pages of their own: another thread's batch shares none)
        self.outputs = ensemble.LaneOutputs(
            zeros((width, n_samples, self.n_sensors)), zeros((width, n_samples, dem.N_ENERGY)),
            zeros((width, n_states, n, 2)), zeros((width, n_states, n, 2)),
            zeros((width, n_states, n)), zeros((width, n_states, n)), zeros(width))
        self.lanes = ensemble.Lanes(zeros(width, np.int64), zeros(width, np.int64),
                                    zeros(width))
        self.lanes.status[:] = ensemble.RUNNING
        self.pair_keys = self.wall_keys = np.empty(0, np.int64)
        self.rebuilds = np.zeros(width, np.int64)  # each lane's own (simulate's count)
        self.reference = None
        # velocity Verlet (every member, or none: group_key): accelerations and ledger
        # rates carried between steps, through list rebuilds (verlet.integrate's carry)
        self.verlet = solver.integrator == "verlet"
        if self.verlet:
            self.carry = ensemble.new_verlet_carry(n, width)
        # Thornton (every member, or none: group_key): per-lane histories and columns
        self.plastic = self.contacts[0].plastic
        self.pair_plastic = self.wall_plastic = ensemble.HERTZ
        if self.plastic:
            self.pair_plastic = self.wall_plastic = ensemble.Plastic(
                *(ensemble.zeros((0, width)) for _ in range(5)))
        self.state = ensemble.new_fields(n, 0, 0, width)
        for b, p in enumerate(packings):
            self.state.x[:, b] = p.position[:, 0]
            self.state.y[:, b] = p.position[:, 1]
            self.state.vx[:, b] = p.velocity[:, 0]
            self.state.vy[:, b] = p.velocity[:, 1]
            self.state.omega[:, b] = p.omega
        self._rebuild()

    def _lists(self) -> tuple[np.ndarray, np.ndarray]:
        """The union of every lane's own candidate lists, as sorted keys: each built
        where ``simulate`` built that lane's, at its half-skin reference."""
        first = self.packings[0]
        n_walls = max(len(first.wall_point), 1)
        pairs, walls = [self.pair_keys[:0]], [self.wall_keys[:0]]
        for b, contacts in enumerate(self.contacts):
            position = np.stack([self.reference[0][:, b], self.reference[1][:, b]], axis=1)
            pair_i, pair_j = build_pairs(position, first.radius, contacts.skin)
            wall_of, wall_particle = build_wall_contacts(position, first.radius,
                                                         first.wall_point, first.wall_normal,
                                                         contacts.skin)
            if first.wall_passes_striker is not None and first.wall_passes_striker.any():
                keep = ~((wall_particle == 0) & first.wall_passes_striker[wall_of])
                wall_of, wall_particle = wall_of[keep], wall_particle[keep]
            pairs.append(pair_i * self.n + pair_j)
            walls.append(wall_particle * n_walls + wall_of)
        return np.unique(np.concatenate(pairs)), np.unique(np.concatenate(walls))

    def _rebuild(self):
        """New shared lists, coefficient rows per lane, slips carried per lane."""
        first = self.packings[0]
        n, width, n_walls = self.n, self.width, max(len(first.wall_point), 1)
        self._move_references()
        pair_keys, wall_keys = self._lists()
        pair_i, pair_j = pair_keys // n, pair_keys % n
        wall_particle, wall_of = wall_keys // n_walls, wall_keys % n_walls
        old_i, old_j = self.pair_keys // n, self.pair_keys % n
        old_particle, old_wall = self.wall_keys // n_walls, self.wall_keys % n_walls
        # a batch is all Hertz or all Thornton (group_key): Thornton's rows have its four
        # columns more, and each contact a history, carried like the slips
        columns = N_COEFFICIENTS if self.plastic else HERTZ_COLUMNS
        pair_rows = np.empty((columns, len(pair_keys), width))
        wall_rows = np.empty((columns, len(wall_keys), width))
        pair_slip = ensemble.zeros((len(pair_keys), width))
        wall_slip = ensemble.zeros((len(wall_keys), width))
        pair_history = ensemble.zeros((len(pair_keys) if self.plastic else 0, width))
        wall_history = ensemble.zeros((len(wall_keys) if self.plastic else 0, width))
        for b, (p, c) in enumerate(zip(self.packings, self.contacts)):
            pair_rows[:, :, b] = pair_coefficients(
                p.radius, p.mass, p.youngs_modulus, p.poisson_ratio, pair_i, pair_j,
                **c.options, **c.pair_options).T
            wall_rows[:, :, b] = wall_coefficients(
                p.radius, p.mass, p.youngs_modulus, p.poisson_ratio, p.wall_normal_compliance,
                p.wall_shear_compliance, wall_particle, wall_of, **c.options,
                **c.wall_options).T
            pair_slip[:, b] = carry_over(old_i, old_j, self.state.pair_slip[:, b], pair_i,
                                         pair_j, n)
            wall_slip[:, b] = carry_over(old_particle, old_wall, self.state.wall_slip[:, b],
                                         wall_particle, wall_of, n_walls)
            if self.plastic:  # (as simulate's _Contacts.rebuild carries them)
                pair_history[:, b] = carry_over(old_i, old_j, self.pair_plastic.history[:, b],
                                                pair_i, pair_j, n)
                wall_history[:, b] = carry_over(old_particle, old_wall,
                                                self.wall_plastic.history[:, b],
                                                wall_particle, wall_of, n_walls)
        self.pair_keys, self.wall_keys = pair_keys, wall_keys
        self.pair_rows = ensemble.LawRows(*(_aligned(r) for r in pair_rows[:HERTZ_COLUMNS]))
        self.wall_rows = ensemble.LawRows(*(_aligned(r) for r in wall_rows[:HERTZ_COLUMNS]))
        if self.plastic:
            self.pair_plastic = ensemble.Plastic(
                pair_history, *(_aligned(r) for r in pair_rows[HERTZ_COLUMNS:]))
            self.wall_plastic = ensemble.Plastic(
                wall_history, *(_aligned(r) for r in wall_rows[HERTZ_COLUMNS:]))
        self.state = self.state._replace(pair_slip=pair_slip, wall_slip=wall_slip)
        self.scratch = [ensemble.new_fields(n, len(pair_keys), len(wall_keys), width)
                        for _ in range(1 if self.verlet else 3)]  # (RK4: k, sum, stage)
        if self.verlet:
            self.verlet_scratch = ensemble.new_verlet_scratch(n, len(pair_keys),
                                                              len(wall_keys), width)
        self.probe = ensemble.new_probe(len(pair_keys), self.n_sensors, width)
        self.topology = ensemble.Topology(pair_i, pair_j, wall_of, wall_particle, first.radius,
                                          first.mass, first.inertia, first.wall_point,
                                          first.wall_normal, self.sensor_slot,
                                          first.position[:, 0].copy())

    def _move_references(self):
        """Half-skin references: every lane's at the start, then only of the running
        lanes that have moved half a skin: those whose own lists ``simulate`` rebuilds
        at this step."""
        if self.reference is None:
            self.reference = (_aligned(self.state.x), _aligned(self.state.y))
            return
        moved = (self.state.x - self.reference[0]) ** 2 + (self.state.y - self.reference[1]) ** 2
        due = (moved.max(axis=0) > self.schedule.half_skin_sq) & \
            (self.lanes.status == ensemble.RUNNING)
        self.rebuilds += due
        self.reference[0][:, due] = self.state.x[:, due]
        self.reference[1][:, due] = self.state.y[:, due]

    def run(self) -> list[Run]:
        """Every lane to the end (or to its instability), on this thread."""
        options = law_options(self.configs[0])
        step = 0
        while True:
            if self.verlet:
                status, step = ensemble.integrate_verlet(
                    step, self.state, *self.scratch, self.carry, self.verlet_scratch,
                    self.pair_rows, self.wall_rows, self.pair_plastic, self.wall_plastic,
                    self.topology, options, self.schedule, *self.reference, self.outputs,
                    self.lanes, self.probe)
            else:
                status, step = ensemble.integrate(
                    step, self.state, *self.scratch, self.pair_rows, self.wall_rows,
                    self.pair_plastic, self.wall_plastic, self.topology, options,
                    self.schedule, *self.reference, self.outputs, self.lanes, self.probe)
            if status != dem.REBUILD:
                return [self._result(b) for b in range(self.width)]
            self._rebuild()

    def _result(self, b: int) -> Run:
        out, config = self.outputs, self.configs[b]
        status = int(self.lanes.status[b])
        status, step = (dem.DONE, self.total_steps) if status == ensemble.RUNNING else \
            (status, int(self.lanes.stopped[b]))
        lane = dem.Outputs(out.sensor_force[b], out.energy[b], out.position[b],
                           out.velocity[b], out.angle[b], out.omega[b],
                           out.initial_energy[b:b + 1])
        threads = max(1, min(config.solver.threads, numba.config.NUMBA_NUM_THREADS))
        return run_result(self.packings[b], config, status, step, lane,
                          float(self.lanes.deepest[b]), int(self.rebuilds[b]),
                          {"integrator": config.solver.integrator, "threads": threads})
