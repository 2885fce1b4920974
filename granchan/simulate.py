"""The time loop around the kernels: config -> packing -> RK4 -> a :class:`~granchan.io.runfile.Run`.

:func:`simulate` is what ``granchan run`` calls, and what notebooks, sweeps
and fits call too. Order of one run (see also ``kernels.rk4.integrate``):

1. build the packing from the config (relaxed to its static equilibrium
   first when the config has ``[precompression]``: granchan.model.precompress) and
   the contact lists (cell grid with a Verlet skin) with their contact
   coefficients (granchan.model.contact);
2. integrate in chunks (for the progress callback); a chunk ends early when
   a particle has moved half a skin, and the lists are then rebuilt with
   the tangential displacements and Thornton histories of surviving
   contacts carried over;
3. within a step: stage-1 force evaluation (with Coulomb truncation and
   sensor/energy sampling on sample steps, state output on output steps),
   stages 2-4, update;
4. on NaN, an overlap beyond ``OVERLAP_LIMIT`` R or a ledger error beyond
   ``LEDGER_TOLERANCE``, stop and return what was computed, with a status.

``solver.integrator`` picks the time loop: "rk4" (``kernels.rk4.integrate``,
the paper's) or "verlet" (``kernels.verlet.integrate``, one force evaluation
per step; docs/integrators.md). ``solver.threads > 1`` sets the loops'
``threaded`` flag: the force kernel runs on that many Numba threads
(``kernels.parallel``; the same numbers as serial, bit for bit).
"""

from __future__ import annotations

import sys
import types
from typing import Callable

import numba
import numpy as np

from granchan.io.runfile import Run
from granchan.model.config import Config, as_config
from granchan.model.contact import pair_coefficients, wall_coefficients
from granchan.model.geometry import Packing, build_packing
from granchan.model.precompress import precompress
from granchan.kernels import dem
from granchan.kernels import parallel, rk4, verlet
from granchan.kernels.neighbors import build_pairs, build_wall_contacts, carry_over

SKIN_FRACTION = 0.1  # Verlet skin as a fraction of the smallest radius
OVERLAP_LIMIT = 0.05  # stop when an overlap exceeds 5% of a bead radius
LEDGER_TOLERANCE = 1e-2  # stop when the ledger is off by more than 1% of E0
CHUNK_STEPS = 4000

STATUS_TEXT = {
    dem.NOT_FINITE: "the state became NaN/inf",
    dem.OVERLAP: "an overlap exceeded {limit:.0%} of a bead radius",
    dem.LEDGER: "the energy ledger drifted by more than {tol:.0%} of the initial energy",
}


class _Contacts:
    """Candidate contact lists and their coefficient rows, rebuilt on demand."""

    def __init__(self, packing: Packing, config: Config):
        contact = config.contact
        self.packing = packing
        self.options = dict(tangential=contact.tangential,
                            axial_damping=contact.axial_damping,
                            rotational_damping=contact.rotational_damping)
        self.pair_options = dict(friction=contact.friction, damping_mass=contact.damping_mass)
        self.wall_options = dict(friction=contact.wall_friction,
                                 wall_stiffness=contact.wall_tangential_stiffness,
                                 wall_damping=contact.wall_tangential_damping)
        if contact.normal == "thornton":  # else the rows get d_y = inf: Hertz
            self.pair_options["yield_pressure"] = packing.yield_pressure
            self.wall_options.update(yield_pressure=packing.yield_pressure,
                                     wall_yield_pressure=packing.wall_yield_pressure)
        self.skin = SKIN_FRACTION * float(packing.radius.min())
        self.pair_i = self.pair_j = np.empty(0, np.int64)
        self.wall_of = self.wall_particle = np.empty(0, np.int64)
        self.pair_slip = self.wall_slip = np.empty(0)
        self.pair_history = self.wall_history = np.empty(0)

    def rebuild(self, position: np.ndarray, pair_slip: np.ndarray, wall_slip: np.ndarray,
                pair_history: np.ndarray, wall_history: np.ndarray):
        p = self.packing
        n = p.size
        pair_i, pair_j = build_pairs(position, p.radius, self.skin)
        wall_of, wall_particle = build_wall_contacts(position, p.radius, p.wall_point,
                                                     p.wall_normal, self.skin)
        if p.wall_passes_striker is not None and p.wall_passes_striker.any():
            # the precompression stop holds the beads, not the striker (granchan.model.precompress)
            keep = ~((wall_particle == 0) & p.wall_passes_striker[wall_of])
            wall_of, wall_particle = wall_of[keep], wall_particle[keep]
        self.pair_slip = carry_over(self.pair_i, self.pair_j, pair_slip, pair_i, pair_j, n)
        self.pair_history = carry_over(self.pair_i, self.pair_j, pair_history, pair_i, pair_j,
                                       n)
        n_walls = max(len(p.wall_point), 1)
        self.wall_slip = carry_over(self.wall_particle, self.wall_of, wall_slip,
                                    wall_particle, wall_of, n_walls)
        self.wall_history = carry_over(self.wall_particle, self.wall_of, wall_history,
                                       wall_particle, wall_of, n_walls)
        self.pair_i, self.pair_j = pair_i, pair_j
        self.wall_of, self.wall_particle = wall_of, wall_particle
        self.pair_coef = pair_coefficients(p.radius, p.mass, p.youngs_modulus, p.poisson_ratio,
                                           pair_i, pair_j, **self.options, **self.pair_options)
        self.wall_coef = wall_coefficients(p.radius, p.mass, p.youngs_modulus, p.poisson_ratio,
                                           p.wall_normal_compliance, p.wall_shear_compliance,
                                           wall_particle, wall_of, **self.options,
                                           **self.wall_options)
        self.reference = position.copy()
        self.lists = dem.ContactList(pair_i, pair_j, self.pair_coef, wall_of, wall_particle,
                                     self.wall_coef)


def ensemble_supported(config: Config) -> bool:
    """Whether an ensemble kernel may run ``config``: those are for Hertz contacts only, so
    a contact.normal = "thornton" config (per-contact plastic history) must take the
    single-run path (:func:`simulate`). Ensemble grouping should ask this."""
    return config.contact.normal == "hertz"


def law_options(config: Config) -> dem.LawOptions:
    """The model switches the contact law reads."""
    return dem.LawOptions(config.contact.coulomb_normal_force == "total",
                          config.contact.torque_arm == "exact")


class _Stepper:
    """The time loop a config asks for (``rk4.integrate`` or ``verlet.integrate``).

    Holds what a loop needs between chunks: Verlet's carried accelerations
    (they survive list rebuilds) and the threaded kernel's contact incidence
    (rebuilt when the contact lists change). ``threads`` is solver.threads
    capped at Numba's thread pool size.
    """

    def __init__(self, config: Config, packing: Packing):
        self.integrator = config.solver.integrator
        self.threads = max(1, min(config.solver.threads, numba.config.NUMBA_NUM_THREADS))
        self.carry = np.zeros(verlet.carry_size(packing.size))
        self._lists = None
        self._incidence = None

    def _incidence_of(self, contacts: dem.ContactList, n: int) -> parallel.Incidence:
        if self.threads == 1:
            empty = np.zeros(1, np.int64)
            return parallel.Incidence(empty, empty, empty)
        if self._lists is not contacts:
            self._incidence = parallel.incidence_of(contacts, n)
            self._lists = contacts
        return self._incidence

    def __call__(self, state, step, contacts, bodies, options, sensing, schedule, reference,
                 outputs):
        incidence = self._incidence_of(contacts, bodies.radius.shape[0])
        threaded = self.threads > 1
        previous = numba.get_num_threads() if threaded else None
        if previous is not None:
            numba.set_num_threads(self.threads)
        try:
            if self.integrator == "verlet":
                return verlet.integrate(state, self.carry, step, contacts, bodies, options,
                                        sensing, schedule, reference, outputs, threaded,
                                        incidence)
            return rk4.integrate(state, step, contacts, bodies, options, sensing, schedule,
                                 reference, outputs, threaded, incidence)
        finally:
            if previous is not None:
                numba.set_num_threads(previous)


def simulate(config: Config, packing: Packing | None = None,
             progress: Callable[[int, int], None] | None = None) -> Run:
    """Run the experiment a config describes; never raises for an unstable run.

    progress(step, total_steps) is called after each chunk.
    An unstable run returns with ``status == "unstable"`` and ``message``
    saying why, holding everything computed up to that point.
    """
    packing = packing if packing is not None else build_packing(config)
    packing = precompress(packing, config)  # a no-op without [precompression]
    solver = config.solver
    dt = solver.dt
    total_steps = int(round(solver.duration / dt))
    sensor_every, output_every = solver.sensor_every, solver.output_every
    n = packing.size
    n_samples = total_steps // sensor_every + 1
    n_states = total_steps // output_every + 1
    sensors = packing.sensors
    sensor_slot = np.full(n, -1, np.int64)
    sensor_slot[sensors] = np.arange(len(sensors))
    x0 = packing.position[:, 0].copy()

    outputs = dem.Outputs(np.zeros((n_samples, len(sensors))), np.zeros((n_samples, dem.N_ENERGY)),
                          np.zeros((n_states, n, 2)), np.zeros((n_states, n, 2)),
                          np.zeros((n_states, n)), np.zeros((n_states, n)), np.zeros(1))
    bodies = dem.Bodies(packing.radius, packing.mass, packing.inertia, packing.wall_point,
                        packing.wall_normal)
    options = law_options(config)
    sensing = dem.Sensing(sensor_slot, x0, sensors)

    contacts = _Contacts(packing, config)
    contacts.rebuild(packing.position, *[np.empty(0)] * 4)
    motion = np.concatenate([packing.position.ravel(), packing.velocity.ravel(),
                             np.zeros(n), packing.omega])
    state = np.concatenate([motion, contacts.pair_slip, contacts.wall_slip,
                            contacts.pair_history, contacts.wall_history,
                            np.zeros(dem.N_LEDGER)])
    half_skin_sq = (0.5 * contacts.skin) ** 2

    stepper = _Stepper(config, packing)
    recorder = _contact_recorder(config, packing)  # output.contacts: lists at output steps
    if recorder is not None:
        recorder.record(0, state, contacts)
    step, rebuilds, status, worst = 0, 0, dem.DONE, 0.0
    while True:
        step_end = min(step + CHUNK_STEPS, total_steps)
        if recorder is not None:
            step_end = recorder.chunk_end(step, step_end)
        schedule = dem.Schedule(dt, step_end, total_steps,
                                sensor_every, output_every, half_skin_sq, OVERLAP_LIMIT,
                                LEDGER_TOLERANCE)
        status, step, chunk_worst = stepper(state, step, contacts.lists, bodies, options,
                                            sensing, schedule, contacts.reference, outputs)
        worst = max(worst, chunk_worst)
        if status == dem.REBUILD:
            at = dem.layout(n, len(contacts.pair_i), len(contacts.wall_of))
            ledger = state[at.ledger:at.total].copy()
            contacts.rebuild(state[at.position:at.velocity].reshape(n, 2).copy(),
                             state[at.pair_slip:at.wall_slip],
                             state[at.wall_slip:at.pair_history],
                             state[at.pair_history:at.wall_history],
                             state[at.wall_history:at.ledger])
            state = np.concatenate([state[:at.pair_slip], contacts.pair_slip,
                                    contacts.wall_slip, contacts.pair_history,
                                    contacts.wall_history, ledger])
            rebuilds += 1
        if recorder is not None and status in (dem.DONE, dem.REBUILD):
            recorder.record(step, state, contacts)
        if status == dem.REBUILD:
            continue
        if progress is not None:
            progress(step, total_steps)
        if status != dem.DONE or step >= total_steps:
            break

    return run_result(packing, config, status, step, outputs, worst, rebuilds,
                      {"integrator": stepper.integrator, "threads": stepper.threads}, recorder)


def run_result(packing: Packing, config: Config, status: int, step: int,
               outputs: dem.Outputs, worst: float, rebuilds: int, extras: dict,
               recorder=None) -> Run:
    """The Run of a run that stopped at ``step`` with a dem status (DONE or a
    reason it went unstable), from its output arrays (``outputs``) and, with
    output.contacts, its contact recorder."""
    solver = config.solver
    dt, sensor_every, output_every = solver.dt, solver.sensor_every, solver.output_every
    total_steps = int(round(solver.duration / dt))
    result_status, message = "complete", ""
    if status != dem.DONE:
        result_status = "unstable"
        message = (STATUS_TEXT[status].format(limit=OVERLAP_LIMIT, tol=LEDGER_TOLERANCE)
                   + f" at t = {step * dt:.6g} s (step {step}); try a smaller solver.dt "
                   f"(now {dt:g} s)")
    if status == dem.DONE:
        kept_samples = total_steps // sensor_every + 1
        kept_states = total_steps // output_every + 1
    else:
        # stopped at a sample step, before its sample (the bad one) and its
        # state output: keep the rows of the steps before it
        kept_samples = step // sensor_every
        kept_states = -(-step // output_every)
    return Run(
        config=config, packing=packing, dt=dt, duration=total_steps * dt, steps=step,
        time=np.arange(kept_states) * output_every * dt,
        position=outputs.position[:kept_states], velocity=outputs.velocity[:kept_states],
        angle=outputs.angle[:kept_states], omega=outputs.omega[:kept_states],
        sensor_time=np.arange(kept_samples) * sensor_every * dt,
        sensor_force=outputs.sensor_force[:kept_samples],
        energy={name: outputs.energy[:kept_samples, k].copy()
                for k, name in enumerate(dem.ENERGY_TERMS)},
        initial_energy=float(outputs.initial_energy[0]),
        status=result_status, message=message, max_overlap_ratio=float(worst),
        rebuilds=rebuilds, extras=extras,
        contacts=recorder.frames(dt, kept_states) if recorder is not None else None,
    )


def _contact_recorder(config: Config, packing: Packing):
    """A :class:`granchan.recorder.ContactRecorder` when the config asks for contacts."""
    if not config.resolved["output"].get("contacts", False):
        return None
    from granchan.recorder import ContactRecorder  # compiles its kernel only when asked for

    return ContactRecorder(config, packing)


class _CallableModule(types.ModuleType):
    """``granchan.simulate`` names both this module and the top-level API function
    (:func:`granchan.api.simulate`); importing the module binds it over the function
    on the package, so the module itself calls like that function."""

    def __call__(self, config, overrides=None, **kwargs):
        return simulate(as_config(config, overrides), **kwargs)


sys.modules[__name__].__class__ = _CallableModule
