"""The time loop around the kernels: config -> packing -> RK4 -> a :class:`~granchan.run.Run`.

:func:`simulate` runs in memory (what notebooks, sweeps and fits call);
``granchan run`` streams the same loop into the run file
(:func:`granchan.streamed.run_to_file`). Both start from :func:`prepare`.
Order of one run (see also ``kernels.rk4.integrate``):

1. build the packing from the config (relaxed to its static equilibrium
   first when the config has ``[precompression]``: granchan.model.precompress) and
   the contact lists (cell grid with a Verlet skin) with their contact
   coefficients (granchan.model.contact);
2. integrate in chunks of about a quarter second of wall time
   (``granchan.loop.TimeLoop``: progress, checkpoints and Ctrl-C are served
   between chunks; the results do not depend on where chunks end); a chunk
   ends early when a particle has moved half a skin, and the lists are then
   rebuilt with the tangential displacements and Thornton histories of
   surviving contacts carried over;
3. within a step: stage-1 force evaluation (with Coulomb truncation and
   sensor/energy sampling on sample steps, state output on output steps),
   stages 2-4, update;
4. on NaN, an overlap beyond ``OVERLAP_LIMIT`` R or a ledger error beyond
   ``LEDGER_TOLERANCE``, stop and return what was computed, with a status.

``solver.integrator`` picks the time loop: "rk4" (``kernels.rk4.integrate``,
the paper's) or "verlet" (``kernels.verlet.integrate``, one force evaluation
per step; docs/integrators.md). A single run runs on one thread:
``solver.threads`` is how many batches of an ensemble run at once
(:func:`granchan.simulate_many`); one large run goes to LAMMPS
(``granchan lammps``, MPI).
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from granchan.run import Run, rotation_angle
from granchan.model.config import Config
from granchan.model.contact import identical_particles, pair_coefficients, wall_coefficients
from granchan.model.geometry import Packing, build_packing
from granchan.model.precompress import precompress
from granchan.kernels import dem
from granchan.kernels import rk4, verlet
from granchan.kernels.neighbors import build_pairs, build_wall_contacts, carry_over
from granchan.loop import MemorySink, TimeLoop, state_tails

SKIN_FRACTION = 0.1  # Verlet skin as a fraction of the smallest radius
OVERLAP_LIMIT = 0.05  # stop when an overlap exceeds 5% of a bead radius
LEDGER_TOLERANCE = 1e-2  # stop when the ledger is off by more than 1% of E0
# A single run's force kernel runs on one thread. v2's threaded kernel was
# slower than serial at 1e5 and 1e6 beads on 2-core machines (docs/kernels.md)
# and cost a serial run 94 s of compile time; solver.threads now counts the
# ensemble batches run at once (granchan.ensemble), and one large run goes to
# LAMMPS (granchan lammps).
SINGLE_RUN_THREADS = 1


def threads_note(config: Config) -> str | None:
    """The one line a single run with solver.threads > 1 prints (None otherwise)."""
    if config.solver.threads <= 1:
        return None
    return (f"solver.threads = {config.solver.threads}: a single run uses one thread "
            "(threads run a sweep's batches at once); for one large run, use "
            "`granchan lammps` (MPI)")

STATUS_TEXT = {
    dem.NOT_FINITE: "the state became NaN/inf",
    dem.OVERLAP: "an overlap exceeded {limit:.0%} of a bead radius",
    dem.LEDGER: "the energy ledger drifted by more than {tol:.0%} of the initial energy",
}


def _carry_vectors(old_first, old_second, old_values, new_first, new_second, stride, width):
    """carry_over for ``width`` values per contact (3D slips: 3), flat in and out."""
    if width == 1:
        return carry_over(old_first, old_second, old_values, new_first, new_second, stride)
    old = np.asarray(old_values).reshape(-1, width)
    columns = [carry_over(old_first, old_second, np.ascontiguousarray(old[:, a]), new_first,
                          new_second, stride) for a in range(width)]
    return np.column_stack(columns).reshape(-1) if columns[0].size else np.zeros(0)


class _Contacts:
    """Candidate contact lists and their coefficient rows, rebuilt on demand."""

    def __init__(self, packing: Packing, config: Config):
        contact = config.contact
        self.packing = packing
        self.dimension = packing.dimension
        self.options = dict(tangential=contact.tangential,
                            axial_damping=contact.axial_damping,
                            rotational_damping=contact.rotational_damping)
        self.pair_options = dict(friction=contact.friction, damping_mass=contact.damping_mass)
        self.wall_options = dict(friction=contact.wall_friction,
                                 wall_stiffness=contact.wall_tangential_stiffness,
                                 wall_damping=contact.wall_tangential_damping)
        # Thornton: rows with its columns, and each contact's history in the state;
        # Hertz: rows of HERTZ_COLUMNS and no histories (granchan.kernels.dem.layout)
        self.plastic = contact.normal == "thornton"
        if self.plastic:
            self.pair_options["yield_pressure"] = packing.yield_pressure
            self.wall_options.update(yield_pressure=packing.yield_pressure,
                                     wall_yield_pressure=packing.wall_yield_pressure)
        self.skin = SKIN_FRACTION * float(packing.radius.min())
        # the lists' index type: int32 (half the bytes an evaluation streams for its pair
        # list, and 24 bytes a bead less at 3 pairs a bead; the indices are the same numbers)
        self.index = np.int32
        self.pair_i = self.pair_j = np.empty(0, self.index)
        self.wall_of = self.wall_particle = np.empty(0, self.index)
        self.pair_slip = self.wall_slip = np.empty(0)
        self.pair_history = self.wall_history = np.empty(0)
        self.one_row = identical_particles(packing, self.plastic)

    def rebuild(self, position: np.ndarray, pair_slip: np.ndarray, wall_slip: np.ndarray,
                pair_history: np.ndarray, wall_history: np.ndarray):
        p = self.packing
        n = p.size
        pair_i, pair_j = build_pairs(position, p.radius, self.skin)
        wall_of, wall_particle = build_wall_contacts(position, p.radius, p.wall_point,
                                                     p.wall_normal, self.skin)
        pair_i, pair_j, wall_of, wall_particle = (  # (int32: the evaluation streams them)
            a.astype(self.index) for a in (pair_i, pair_j, wall_of, wall_particle))
        if p.wall_passes_striker is not None and p.wall_passes_striker.any():
            # the precompression stop holds the beads, not the striker (granchan.model.precompress)
            keep = ~((wall_particle == 0) & p.wall_passes_striker[wall_of])
            wall_of, wall_particle = wall_of[keep], wall_particle[keep]
        width = 3 if self.dimension == 3 else 1  # a 3D slip is a 3-vector
        self.pair_slip = _carry_vectors(self.pair_i, self.pair_j, pair_slip, pair_i, pair_j, n,
                                        width)
        n_walls = max(len(p.wall_point), 1)
        self.wall_slip = _carry_vectors(self.wall_particle, self.wall_of, wall_slip,
                                        wall_particle, wall_of, n_walls, width)
        if self.plastic:  # (a Hertz run keeps none: empty)
            self.pair_history = carry_over(self.pair_i, self.pair_j, pair_history, pair_i,
                                           pair_j, n)
            self.wall_history = carry_over(self.wall_particle, self.wall_of, wall_history,
                                           wall_particle, wall_of, n_walls)
        self._adopt(pair_i, pair_j, wall_of, wall_particle, position.copy())

    def _adopt(self, pair_i, pair_j, wall_of, wall_particle, reference):
        """Take these lists (built at ``reference`` (N, 2)) and compute their coefficients."""
        p = self.packing
        self.pair_i, self.pair_j = pair_i, pair_j
        self.wall_of, self.wall_particle = wall_of, wall_particle
        # identical particles: one row for every pair (rows c * law.row_step)
        first, second = (pair_i[:1], pair_j[:1]) if self.one_row else (pair_i, pair_j)
        self.pair_coef = pair_coefficients(p.radius, p.mass, p.youngs_modulus, p.poisson_ratio,
                                           first, second, **self.options, **self.pair_options)
        self.wall_coef = wall_coefficients(p.radius, p.mass, p.youngs_modulus, p.poisson_ratio,
                                           p.wall_normal_compliance, p.wall_shear_compliance,
                                           wall_particle, wall_of, **self.options,
                                           **self.wall_options)
        self.reference = reference
        self.lists = dem.ContactList(pair_i, pair_j, self.pair_coef, wall_of, wall_particle,
                                     self.wall_coef)

    def saved(self) -> dict[str, np.ndarray]:
        """What a checkpoint keeps of the lists (the per-contact state is in the state
        vector; a new per-contact array kept here goes in this dict too)."""
        return {"pair_i": self.pair_i, "pair_j": self.pair_j, "wall_of": self.wall_of,
                "wall_particle": self.wall_particle, "reference": self.reference}

    def restore(self, saved: dict[str, np.ndarray]) -> None:
        """The lists :meth:`saved` returned (coefficients recomputed: the same numbers)."""
        ints = {k: np.ascontiguousarray(saved[k], dtype=self.index)
                for k in ("pair_i", "pair_j", "wall_of", "wall_particle")}
        self._adopt(ints["pair_i"], ints["pair_j"], ints["wall_of"], ints["wall_particle"],
                    np.ascontiguousarray(saved["reference"], dtype=np.float64))


ENSEMBLE_NORMAL_LAWS = ("hertz", "thornton")  # what the ensemble kernel's lanes run


def ensemble_supported(config: Config) -> bool:
    """Whether the ensemble kernel (granchan.kernels.ensemble) has ``config``'s contact law:
    Hertz, and Thornton with its per-contact histories and plastic-loss term (a batch is
    one or the other: granchan.ensemble.group_key). Ensemble grouping should ask this."""
    return config.contact.normal in ENSEMBLE_NORMAL_LAWS


def law_options(config: Config) -> dem.LawOptions:
    """The model switches the contact law reads."""
    return dem.LawOptions(config.contact.coulomb_normal_force == "total",
                          config.contact.torque_arm == "exact")


def time_loop(integrator: str, dimension: int):
    """The kernel of ``integrator`` ("rk4" or "verlet") in ``dimension`` (2 or 3): one loop
    each, built per dimension (kernels/rk4.py), so a 2D run compiles no 3D code."""
    if integrator == "verlet":
        return verlet.integrate if dimension == 2 else verlet.integrate3
    return rk4.integrate if dimension == 2 else rk4.integrate3


def carry_size(integrator: str, dimension: int, n: int) -> int:
    """Length of the vector a time loop carries between chunks (Verlet's accelerations and
    ledger rates; RK4 carries none)."""
    return verlet.carry_size(n, dimension) if integrator == "verlet" else 0


class _Stepper:
    """The time loop a config asks for (:func:`time_loop`).

    Holds what a loop needs between chunks: Verlet's carried accelerations
    (they survive list rebuilds). ``threads`` is 1: a single run runs on one
    thread whatever solver.threads says (:data:`SINGLE_RUN_THREADS`).
    """

    def __init__(self, config: Config, packing: Packing):
        self.integrator = config.solver.integrator
        self.threads = SINGLE_RUN_THREADS
        self.kernel = time_loop(self.integrator, packing.dimension)
        # Verlet's accelerations carried between steps (they survive list rebuilds)
        self.carry = np.zeros(carry_size(self.integrator, packing.dimension, packing.size))

    def saved(self) -> dict[str, np.ndarray]:
        return {"carry": self.carry}

    def restore(self, saved: dict[str, np.ndarray]) -> None:
        self.carry = np.ascontiguousarray(saved["carry"], dtype=np.float64)

    def __call__(self, state, step, contacts, bodies, options, sensing, schedule, reference,
                 outputs):
        if self.integrator == "verlet":
            return self.kernel(state, self.carry, step, contacts, bodies, options, sensing,
                               schedule, reference, outputs)
        return self.kernel(state, step, contacts, bodies, options, sensing, schedule,
                           reference, outputs)


def kernels_cold(integrator: str, dimension: int = 2) -> bool:
    """Whether the time loop of ``integrator`` ("rk4" or "verlet") must be compiled before it
    runs: no machine code for it in this process and none in Numba's on-disk cache (no
    index, or one that the sources' content stamp makes stale: kernels/_jit.py)."""
    kernel = time_loop(integrator, dimension)
    if kernel.overloads:
        return False
    cache_file = getattr(kernel._cache, "_cache_file", None)
    if cache_file is None:  # (no cache: NUMBA_DISABLE_JIT or a cache-less locator)
        return True
    try:
        return not cache_file._load_index()
    except Exception:  # an unreadable index is compiled afresh by Numba too
        return True


def prepare(config: Config, packing: Packing | None = None) -> TimeLoop:
    """The time loop of a config at step 0: packing, contact lists, state, integrator."""
    packing = packing if packing is not None else build_packing(config)
    packing = precompress(packing, config)  # a no-op without [precompression]
    solver = config.solver
    n = packing.size
    sensors = packing.sensors
    sensor_slot = np.full(n, -1, np.int64)
    sensor_slot[sensors] = np.arange(len(sensors))
    bodies = dem.Bodies(packing.radius, packing.mass, packing.inertia, packing.wall_point,
                        packing.wall_normal)
    sensing = dem.Sensing(sensor_slot, packing.position[:, 0].copy(), sensors)

    dimension = packing.dimension
    contacts = _Contacts(packing, config)
    contacts.rebuild(packing.position, *[np.empty(0)] * 4)
    if dimension == 3:  # orientations start at the identity (1, 0, 0, 0)
        turned = np.zeros((n, 4))
        turned[:, 0] = 1.0
        motion = np.concatenate([packing.position.ravel(), packing.velocity.ravel(),
                                 turned.ravel(), packing.omega.ravel()])
    else:
        motion = np.concatenate([packing.position.ravel(), packing.velocity.ravel(),
                                 np.zeros(n), packing.omega])
    state = np.concatenate([motion, contacts.pair_slip, contacts.wall_slip,
                            contacts.pair_history, contacts.wall_history,
                            np.zeros(dem.N_LEDGER)])
    run = dict(dt=solver.dt, total_steps=int(round(solver.duration / solver.dt)),
               sensor_every=solver.sensor_every, output_every=solver.output_every,
               half_skin_sq=(0.5 * contacts.skin) ** 2, overlap_limit=OVERLAP_LIMIT,
               ledger_tolerance=LEDGER_TOLERANCE, n=n, dimension=dimension)
    loop = TimeLoop(state, contacts, _Stepper(config, packing),
                    _contact_recorder(config, packing),  # output.contacts: lists at output steps
                    bodies, law_options(config), sensing, run)
    loop.packing, loop.config = packing, config
    return loop


def row_counts(loop: TimeLoop) -> tuple[int, int]:
    """(sample rows, state rows) of the whole run."""
    r = loop.run
    return r["total_steps"] // r["sensor_every"] + 1, r["total_steps"] // r["output_every"] + 1


def simulate(config: Config, packing: Packing | None = None,
             progress: Callable[[int, int], None] | None = None) -> Run:
    """Run the experiment a config describes, in memory; never raises for an unstable run.

    progress(step, total_steps) is called after each chunk (about every
    granchan.loop.CHUNK_SECONDS). An unstable run returns with ``status ==
    "unstable"`` and ``message`` saying why, holding everything computed up to that point.
    """
    loop = prepare(config, packing)
    n_samples, n_states = row_counts(loop)
    sink = MemorySink(n_samples, n_states, loop.run["n"], len(loop.packing.sensors),
                      loop.initial_energy, loop.run["dimension"])
    total = loop.run["total_steps"]
    loop.advance(sink, on_chunk=None if progress is None else
                 (lambda lp: progress(lp.step, total)))
    out = sink.outputs
    return result_of(loop, {name: getattr(out, name)[:loop.states] for name in STATE_NAMES},
                     out.sensor_force[:loop.samples], out.energy[:loop.samples])


STATE_NAMES = ("position", "velocity", "angle", "omega")


def status_of(loop: TimeLoop) -> tuple[str, str]:
    """(status, message) of a finished loop: "complete" or "unstable" with the reason."""
    return _status(loop.status, loop.step, loop.run["dt"])


def _status(code: int, step: int, dt: float) -> tuple[str, str]:
    if code == dem.DONE:
        return "complete", ""
    return "unstable", (STATUS_TEXT[code].format(limit=OVERLAP_LIMIT, tol=LEDGER_TOLERANCE)
                        + f" at t = {step * dt:.6g} s (step {step}); try a smaller "
                        f"solver.dt (now {dt:g} s)")


def run_result(packing: Packing, config: Config, code: int, step: int, outputs: dem.Outputs,
               worst: float, rebuilds: int, extras: dict) -> Run:
    """The Run of a run that stopped at ``step`` with a dem status code (DONE or why it
    went unstable), from whole-run output arrays (the ensemble's lanes use this)."""
    solver = config.solver
    dt, se, oe = solver.dt, solver.sensor_every, solver.output_every
    total_steps = int(round(solver.duration / dt))
    if code == dem.DONE:
        samples, states = total_steps // se + 1, total_steps // oe + 1
    else:  # stopped at a sample step, before its (bad) sample and state: the rows before it
        samples, states = step // se, -(-step // oe)
    status, message = _status(code, step, dt)
    return Run(
        config=config, packing=packing, dt=dt, duration=total_steps * dt, steps=step,
        time=np.arange(states) * oe * dt, position=outputs.position[:states],
        velocity=outputs.velocity[:states], angle=outputs.angle[:states],
        omega=outputs.omega[:states], sensor_time=np.arange(samples) * se * dt,
        sensor_force=outputs.sensor_force[:samples],
        energy={name: outputs.energy[:samples, k].copy()
                for k, name in enumerate(dem.ENERGY_TERMS)},
        initial_energy=float(outputs.initial_energy[0]), status=status, message=message,
        max_overlap_ratio=float(worst), rebuilds=rebuilds, extras=extras)


def result_of(loop: TimeLoop, states: dict[str, np.ndarray], sensor_force: np.ndarray,
              energy: np.ndarray) -> Run:
    """The :class:`Run` of a finished loop, given its rows (a state left out: empty)."""
    r = loop.run
    dt, se, oe = r["dt"], r["sensor_every"], r["output_every"]
    status, message = status_of(loop)
    n = r["n"]
    dimension = r["dimension"]
    tails = state_tails(dimension)
    states = {name: states.get(name, np.zeros((0, n, *tails[name]))) for name in STATE_NAMES}
    orientation = None
    if dimension == 3:  # the kernel's angle rows are the orientations
        orientation = states["angle"]
        states["angle"] = rotation_angle(orientation)
    return Run(
        config=loop.config, packing=loop.packing, dt=dt, duration=r["total_steps"] * dt,
        steps=loop.step, time=np.arange(loop.states) * oe * dt,
        position=states["position"], velocity=states["velocity"], angle=states["angle"],
        omega=states["omega"], sensor_time=np.arange(loop.samples) * se * dt,
        sensor_force=sensor_force,
        energy={name: energy[:, k].copy() for k, name in enumerate(dem.ENERGY_TERMS)},
        initial_energy=float(loop.initial_energy[0]), status=status, message=message,
        max_overlap_ratio=float(loop.worst), rebuilds=loop.rebuilds,
        extras={"integrator": loop.stepper.integrator, "threads": loop.stepper.threads},
        contacts=(loop.recorder.frames(dt, loop.states) if loop.recorder is not None
                  else None),
        orientation=orientation,
    )




def _contact_recorder(config: Config, packing: Packing):
    """A :class:`granchan.recorder.ContactRecorder` when the config asks for contacts."""
    if not config.resolved["output"].get("contacts", False):
        return None
    from granchan.recorder import ContactRecorder  # compiles its kernel only when asked for

    return ContactRecorder(config, packing)
