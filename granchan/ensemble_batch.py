"""One ensemble batch: its members' lanes, shared lists, fields, outputs and time loop.

:class:`Batch` is what :func:`granchan.ensemble.simulate_many` runs for each
group of configs that share contact candidates: the lane kernels
(:mod:`granchan.kernels.ensemble`) called chunk by chunk by the driver of every
run (:func:`granchan.loop.drive`), the shared candidate lists rebuilt when a
running member has moved half a skin, each member's slips and Thornton
histories carried over on its own, and :meth:`Batch.saved` /
:meth:`Batch.restore` for checkpoints (everything carried between chunks, by
name). Every member's result is ``simulate``'s bit for bit.

Outputs: the whole run's rows per lane, or (``sinks``, one per member) buffers of
at most :data:`BUFFER_BYTES` handed to the sinks when full, at the end and before
a checkpoint (:meth:`Batch.commit`), which then holds no rows.
"""

from __future__ import annotations

import numba
import numpy as np

from granchan.kernels import dem, ensemble
from granchan.kernels.ensemble import aligned
from granchan.kernels.neighbors import build_pairs, build_wall_contacts, carry_over
from granchan.loop import drive
from granchan.model.config import Config
from granchan.model.contact import (HERTZ_COLUMNS, N_COEFFICIENTS, pair_coefficients,
                                    wall_coefficients)
from granchan.model.geometry import Packing, x0_ranks
from granchan.run import Run
from granchan.simulation import (LEDGER_TOLERANCE, OVERLAP_LIMIT, _Contacts, law_options,
                                 run_result)


BUFFER_BYTES = 64 << 20  # a streamed batch's rows held between appends (all lanes)


class Batch:
    """One group's lanes: their shared lists, fields, outputs and the time loop."""

    def __init__(self, configs: list[Config], packings: list[Packing], sinks=None):
        self.configs, self.packings, self.sinks = configs, packings, sinks
        self.contacts = [_Contacts(p, c) for p, c in zip(packings, configs)]
        first, solver = packings[0], configs[0].solver
        self.n, self.width = first.size, len(configs)
        self.total_steps = int(round(solver.duration / solver.dt))
        self.schedule = dem.Schedule(solver.dt, self.total_steps, self.total_steps,
                                     solver.sensor_every, solver.output_every,
                                     (0.5 * self.contacts[0].skin) ** 2, OVERLAP_LIMIT,
                                     LEDGER_TOLERANCE, 0, 0)
        sensors = np.asarray(first.sensors)
        self.sensor_slot = np.full(self.n, -1, np.int64)
        self.sensor_slot[sensors] = np.arange(len(sensors))
        self.n_sensors = len(sensors)
        n, width = self.n, self.width
        n_samples = self.total_steps // solver.sensor_every + 1
        n_states = self.total_steps // solver.output_every + 1
        zeros = ensemble.zeros  # (on pages of their own: another thread's batch shares none)
        self.end = 0  # one past the last step the running lanes recorded (rows: recorded)
        self.row0 = (0, 0)  # streamed: the first sample and state row the buffers hold
        self.lane_rows = np.zeros((width, 2), np.int64)  # each lane's rows in its sink
        self.initial_energy = zeros(width)
        self.outputs = None
        if sinks is None:  # in memory: the whole run's rows
            self._buffers(n_samples, n_states)
        else:  # streamed: chunk buffers of at most BUFFER_BYTES, their rows handed to sinks
            self.frames = max(1, BUFFER_BYTES // (48 * n * width))
            self.rows = max(1, BUFFER_BYTES // (8 * (self.n_sensors + dem.N_ENERGY) * width))
        self.lanes = ensemble.Lanes(zeros(width, np.int64), zeros(width, np.int64),
                                    zeros(width))
        self.lanes.status[:] = ensemble.RUNNING
        self.pair_keys = self.wall_keys = np.empty(0, np.int64)
        self.rebuilds = np.zeros(width, np.int64)  # each lane's own (simulate's count)
        self.reference = None
        self.step = 0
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
        # each member's own radii, masses and inertias (N, B) and half skin (B,)
        self.radius, self.mass, self.inertia = (
            aligned(np.stack([getattr(p, name) for p in packings], axis=1))
            for name in ("radius", "mass", "inertia"))
        self.half_skin_sq = aligned(np.array([(0.5 * c.skin) ** 2 for c in self.contacts]))
        self.x0_rank = x0_ranks(first)  # (the same for every member: group_key)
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
        for b, (contacts, packing) in enumerate(zip(self.contacts, self.packings)):
            position = np.stack([self.reference[0][:, b], self.reference[1][:, b]], axis=1)
            pair_i, pair_j = build_pairs(position, packing.radius, contacts.skin)
            wall_of, wall_particle = build_wall_contacts(position, packing.radius,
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
        self._move_references()
        self._relist()

    def _relist(self):
        """The shared lists at the current references: coefficient rows per lane, slips
        (and Thornton histories) carried over per lane from the lists before."""
        first = self.packings[0]
        n, width, n_walls = self.n, self.width, max(len(first.wall_point), 1)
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
        self.pair_rows = ensemble.LawRows(*(aligned(r) for r in pair_rows[:HERTZ_COLUMNS]))
        self.wall_rows = ensemble.LawRows(*(aligned(r) for r in wall_rows[:HERTZ_COLUMNS]))
        if self.plastic:
            self.pair_plastic = ensemble.Plastic(
                pair_history, *(aligned(r) for r in pair_rows[HERTZ_COLUMNS:]))
            self.wall_plastic = ensemble.Plastic(
                wall_history, *(aligned(r) for r in wall_rows[HERTZ_COLUMNS:]))
        self.state = self.state._replace(pair_slip=pair_slip, wall_slip=wall_slip)
        self.scratch = [ensemble.new_fields(n, len(pair_keys), len(wall_keys), width)
                        for _ in range(1 if self.verlet else 3)]  # (RK4: k, sum, stage)
        if self.verlet:
            self.verlet_scratch = ensemble.new_verlet_scratch(n, len(pair_keys),
                                                              len(wall_keys), width)
        self.probe = ensemble.new_probe(len(pair_keys), self.n_sensors, width)
        self.topology = ensemble.Topology(pair_i, pair_j, wall_of, wall_particle, self.radius,
                                          self.mass, self.inertia, first.wall_point,
                                          first.wall_normal, self.sensor_slot, self.x0_rank,
                                          self.half_skin_sq)

    def _move_references(self):
        """Half-skin references: every lane's at the start, then only of the running
        lanes that have moved half a skin: those whose own lists ``simulate`` rebuilds
        at this step."""
        if self.reference is None:
            self.reference = (aligned(self.state.x), aligned(self.state.y))
            return
        moved = (self.state.x - self.reference[0]) ** 2 + (self.state.y - self.reference[1]) ** 2
        due = (moved.max(axis=0) > self.half_skin_sq) & \
            (self.lanes.status == ensemble.RUNNING)
        self.rebuilds += due
        self.reference[0][:, due] = self.state.x[:, due]
        self.reference[1][:, due] = self.state.y[:, due]

    def run(self, stop=None, on_chunk=None) -> bool:
        """Every lane to the end (or to its instability), on this thread; True when done
        (:meth:`results`), False where stop() said so at a chunk boundary.

        The kernel is called in chunks of about :data:`granchan.loop.CHUNK_SECONDS`
        (:func:`granchan.loop.drive`, as a single run's); where a chunk ends changes no
        number (the kernels carry everything between calls). At a chunk boundary the
        batch is consistent: :meth:`saved` holds all it needs to go on. on_chunk(batch)
        after each chunk (progress, periodic checkpoints).
        """
        done = drive(self, self._chunk, stop, on_chunk)
        if done:
            self.commit()
        return done

    def _chunk(self, steps: int) -> None:
        """One kernel call of at most ``steps`` steps for every lane (then a list rebuild
        if the kernel asked for one)."""
        options = law_options(self.configs[0])
        schedule = self._chunk_schedule(steps)
        if self.verlet:
            status, self.step = ensemble.integrate_verlet(
                self.step, self.state, *self.scratch, self.carry, self.verlet_scratch,
                self.pair_rows, self.wall_rows, self.pair_plastic, self.wall_plastic,
                self.topology, options, schedule, *self.reference, self.outputs,
                self.lanes, self.probe)
        else:
            status, self.step = ensemble.integrate(
                self.step, self.state, *self.scratch, self.pair_rows, self.wall_rows,
                self.pair_plastic, self.wall_plastic, self.topology, options,
                schedule, *self.reference, self.outputs, self.lanes, self.probe)
        # one past the last step recorded (as TimeLoop's: RK4 records a step before
        # taking it, and the last step; Verlet after)
        self.end = self.step + 1 if self.verlet or self.step >= self.total_steps \
            else self.step
        if status == dem.REBUILD:
            self._rebuild()

    def _chunk_schedule(self, steps: int) -> dem.Schedule:
        """The next chunk's schedule: at most ``steps`` steps, and streamed no more rows
        than the buffers hold (full ones are handed to the sinks first)."""
        step_end = min(self.step + steps, self.total_steps)
        if self.sinks is None:
            return self.schedule._replace(step_end=step_end)
        se, oe = self.schedule.sensor_every, self.schedule.output_every

        def last_step():  # the last step whose rows the buffers hold from their first row
            return min(step_end, (self.row0[1] + self.frames) * oe - 1,
                       (self.row0[0] + self.rows) * se - 1)

        if last_step() <= self.step:
            self.commit()  # (the buffers are full)
        step_end = min(max(self.step + 1, last_step()), self.total_steps)
        self._buffers(step_end // se - self.row0[0] + 1, step_end // oe - self.row0[1] + 1)
        return self.schedule._replace(step_end=step_end, sample_row0=self.row0[0],
                                      state_row0=self.row0[1])

    def _buffers(self, sample_rows: int, state_rows: int) -> None:
        """Outputs of at least so many sample and state rows per lane (kept if they are)."""
        out = self.outputs
        if out is not None:
            if out.energy.shape[1] >= sample_rows and out.angle.shape[1] >= state_rows:
                return
            held_samples, held_states = out.energy.shape[1], out.angle.shape[1]
            if self.sinks is not None:  # streamed: double (each growth is a copy)
                all_samples, all_states = self.recorded(self.total_steps + 1)
                sample_rows = max(sample_rows, min(2 * held_samples, self.rows,
                                                   all_samples - self.row0[0]))
                state_rows = max(state_rows, min(2 * held_states, self.frames,
                                                 all_states - self.row0[1]))
            sample_rows, state_rows = max(sample_rows, held_samples), max(state_rows, held_states)
        zeros, n, width = ensemble.zeros, self.n, self.width
        fresh = ensemble.LaneOutputs(
            zeros((width, sample_rows, self.n_sensors)),
            zeros((width, sample_rows, dem.N_ENERGY)), zeros((width, state_rows, n, 2)),
            zeros((width, state_rows, n, 2)), zeros((width, state_rows, n)),
            zeros((width, state_rows, n)), self.initial_energy)
        for old, new in zip(out[:-1] if out is not None else (), fresh[:-1]):
            new[:, :old.shape[1]] = old  # (rows not yet handed over stay)
        self.outputs = fresh

    def recorded(self, end: int | None = None) -> tuple[int, int]:
        """(sample rows, state rows) recorded before step ``end`` (default :attr:`end`)."""
        end = self.end if end is None else end
        return -(-end // self.schedule.sensor_every), -(-end // self.schedule.output_every)

    def commit(self) -> None:
        """Streamed: hand each lane's rows held in the buffers to its sink
        (``append_samples(sensor_force, energy)``, ``append_states({name: rows})``, as
        :class:`granchan.io.stream.RunStream`); the buffers then start at the next row.
        Called when they are full, at the end, and by :meth:`saved` (a checkpoint counts
        the rows in the sinks)."""
        if self.sinks is None:
            return
        out, (first_sample, first_state) = self.outputs, self.row0
        for b, sink in enumerate(self.sinks):
            lane_end = self.end if self.lanes.status[b] == ensemble.RUNNING else \
                min(self.end, int(self.lanes.stopped[b]))
            samples, states = self.recorded(lane_end)
            had_samples, had_states = (int(k) for k in self.lane_rows[b])
            if samples > had_samples:
                rows = slice(had_samples - first_sample, samples - first_sample)
                sink.append_samples(out.sensor_force[b, rows], out.energy[b, rows])
            if states > had_states:
                rows = slice(had_states - first_state, states - first_state)
                sink.append_states({"position": out.position[b, rows],
                                    "velocity": out.velocity[b, rows],
                                    "angle": out.angle[b, rows], "omega": out.omega[b, rows]})
            self.lane_rows[b] = max(samples, had_samples), max(states, had_states)
        self.row0 = self.recorded()

    @property
    def finished(self) -> bool:
        """Every lane at the end, or stopped."""
        return self.step >= self.total_steps or not (self.lanes.status == ensemble.RUNNING).any()

    # ------------------------------------------------------------ checkpoints
    def saved(self) -> tuple[dict[str, np.ndarray], dict]:
        """(arrays, counters): everything the batch carries between chunks, by name (the
        lists are rebuilt from their keys and references; the rest is derived)."""
        arrays = {"reference/x": self.reference[0], "reference/y": self.reference[1],
                  "pair_keys": self.pair_keys, "wall_keys": self.wall_keys,
                  "rebuilds": self.rebuilds}
        parts = {"state": self.state, "lanes": self.lanes}
        if self.verlet:
            parts["carry"] = self.carry
        for prefix, group in parts.items():
            arrays.update({f"{prefix}/{name}": value
                           for name, value in zip(group._fields, group)})
        arrays["outputs/initial_energy"] = self.initial_energy
        counters = {"step": self.step, "width": self.width}
        if self.sinks is not None:  # streamed: the rows are in the sinks; how many each has
            self.commit()
            for sink in self.sinks:  # (on disk: the checkpoint counts them)
                sink.flush()
            arrays["lane_rows"] = self.lane_rows
            samples, states = self.recorded()
            counters.update(samples=samples, states=states, end=self.end)
        else:  # the outputs' rows up to this step (the rest are still zeros)
            solver = self.configs[0].solver
            rows = {"sensor_force": self.step // solver.sensor_every + 1,
                    "energy": self.step // solver.sensor_every + 1}
            for name, value in zip(self.outputs._fields[:-1], self.outputs[:-1]):
                arrays[f"outputs/{name}"] = \
                    value[:, :rows.get(name, self.step // solver.output_every + 1)]
        if self.plastic:
            arrays["pair_history"] = self.pair_plastic.history
            arrays["wall_history"] = self.wall_plastic.history
        return arrays, counters

    def restore(self, arrays: dict[str, np.ndarray], counters: dict) -> None:
        """Continue from what :meth:`saved` returned (bit for bit): every array copied
        into this batch's own aligned blocks, the lists rebuilt from the saved keys."""
        def into(group, prefix):
            for name, target in zip(group._fields, group):
                value = arrays[f"{prefix}/{name}"]
                target[(slice(None), slice(0, value.shape[1])) if value.ndim > 1 else ...] = value
        self.step = int(counters["step"])
        if self.sinks is not None:  # (the caller keeps only these rows of each sink)
            self.lane_rows[:] = arrays["lane_rows"]
            self.end = int(counters["end"])
            self.row0 = self.recorded()
            self.initial_energy[:] = arrays["outputs/initial_energy"]
        else:
            into(self.outputs, "outputs")
        into(self.lanes, "lanes")
        if self.verlet:
            into(self.carry, "carry")
        self.rebuilds[:] = arrays["rebuilds"]
        self.reference = (aligned(arrays["reference/x"]), aligned(arrays["reference/y"]))
        self.pair_keys = np.asarray(arrays["pair_keys"], np.int64)
        self.wall_keys = np.asarray(arrays["wall_keys"], np.int64)
        self.state = ensemble.Fields(*(aligned(arrays[f"state/{name}"])
                                       for name in ensemble.Fields._fields))
        if self.plastic:
            self.pair_plastic = self.pair_plastic._replace(
                history=aligned(arrays["pair_history"]))
            self.wall_plastic = self.wall_plastic._replace(
                history=aligned(arrays["wall_history"]))
        self._relist()  # (the saved keys again: the references are those they were built at)
        if not (np.array_equal(self.pair_keys, arrays["pair_keys"])
                and np.array_equal(self.wall_keys, arrays["wall_keys"])):
            raise ValueError("the checkpoint's contact lists are not this batch's")

    def result(self, b: int, energy: np.ndarray | None = None) -> Run:
        """Lane b's Run, once :meth:`run` is done. Streamed: give its energy rows
        (samples, N_ENERGY) as read back from its sink; the Run then holds no other rows."""
        out, config = self.outputs, self.configs[b]
        status = int(self.lanes.status[b])
        status, step = (dem.DONE, self.total_steps) if status == ensemble.RUNNING else \
            (status, int(self.lanes.stopped[b]))
        if energy is None:
            lane = dem.Outputs(out.sensor_force[b], out.energy[b], out.position[b],
                               out.velocity[b], out.angle[b], out.omega[b],
                               out.initial_energy[b:b + 1])
        else:  # streamed: the rows are in the sink
            n = self.n
            lane = dem.Outputs(np.zeros((0, self.n_sensors)), energy, np.zeros((0, n, 2)),
                               np.zeros((0, n, 2)), np.zeros((0, n)), np.zeros((0, n)),
                               self.initial_energy[b:b + 1])
        threads = max(1, min(config.solver.threads, numba.config.NUMBA_NUM_THREADS))
        return run_result(self.packings[b], config, status, step, lane,
                          float(self.lanes.deepest[b]), int(self.rebuilds[b]),
                          {"integrator": config.solver.integrator, "threads": threads})
