"""The classical RK4 time loop (the paper's integrator), serial or threaded by a flag.

One loop for both strategies: ``threaded`` picks the force evaluation
(``dem.evaluate`` or its threaded twin ``parallel.evaluate``, the same
numbers bit for bit) and the element-wise stage updates (a plain loop or a
``prange`` loop, the same arithmetic). The choices are written out at each
call site: a Numba helper that takes arrays, even inlined, counts
references on every call, which cost 15-25% of a small run's step here. The velocity-Verlet loop
(:mod:`granchan.kernels.verlet`) calls the same evaluations.
"""

import sys

import numpy as np
from numba import prange

from granchan.kernels import _jit, dem, law, parallel, plastic
from granchan.kernels._jit import jit


@jit(parallel=True)
def _first_threaded(state, k_stage, acc, stage, half):
    for k in prange(state.shape[0]):
        acc[k] = k_stage[k]
        stage[k] = state[k] + half * k_stage[k]


@jit(parallel=True)
def _middle_threaded(state, k_stage, acc, stage, h):
    for k in prange(state.shape[0]):
        acc[k] += 2.0 * k_stage[k]
        stage[k] = state[k] + h * k_stage[k]


@jit(parallel=True)
def _last_threaded(state, k_stage, acc, sixth):
    for k in prange(state.shape[0]):
        state[k] = state[k] + sixth * (acc[k] + k_stage[k])


@jit
def integrate(state, step, contacts, bodies, options, sensing, schedule, reference, outputs,
              threaded, incidence):
    """Advance ``state`` by classical RK4 from ``step`` towards schedule.step_end (fixed dt).

    Order within a step: (1) if any particle moved more than half the skin
    since the contact lists were built (``reference`` (N, 2)), return REBUILD;
    (2) stage-1 evaluation at y_n, which first truncates Coulomb springs and
    resets opened contacts, then, on sample steps, records sensor forces and
    the energy ledger (and checks stability) and, on output steps, the state;
    (3) stages 2-4 and the RK4 update. After the last step of the run
    (step == total_steps) the final state is sampled the same way.

    threaded: evaluate with ``parallel.evaluate`` (``incidence`` a
    parallel.Incidence; unused, may hold empty arrays, when serial) and do
    the stage updates on threads.
    Returns (status, step reached, largest overlap / R over the samples).
    """
    # (One function past 80 lines on purpose: splitting its loops into helpers
    # that take arrays makes Numba count references on every call, measured
    # at 15-25% of a small run's step; see kernels/rk4.py.)
    n = bodies.radius.shape[0]
    at = dem.layout(n, contacts.pair_i.shape[0], contacts.wall_of.shape[0],
                    contacts.pair_coef.shape[1] > dem.HERTZ_COLUMNS)
    n_sensors = outputs.sensor_force.shape[1]
    # no copy of the step's start: state is y_n until the last update (stages 2-4
    # evaluate ``stage``; only stage 1's truncation writes state, before any use)
    stage = np.empty(at.total)
    acc = np.empty(at.total)
    k_stage = np.empty(at.total)
    scratch = parallel.new_scratch(contacts, threaded)
    probe = dem.Probe(np.zeros(n_sensors), np.zeros(n_sensors), np.zeros(dem.N_ENERGY),
                      np.zeros(1))
    deepest = 0.0
    position = state[at.position:at.velocity].reshape(n, 2)
    dt = schedule.dt
    half = 0.5 * dt
    sixth = dt / 6.0
    total = at.total
    while True:
        at_end = step >= schedule.step_end
        if at_end and step < schedule.total_steps:
            return dem.DONE, step, deepest
        if not at_end and dem.max_displacement_sq(position, reference) > schedule.half_skin_sq:
            return dem.REBUILD, step, deepest
        sample = step % schedule.sensor_every == 0
        if threaded:
            parallel.evaluate(state, k_stage, contacts, bodies, options, True, sample, sensing,
                              probe, incidence, scratch)
        else:
            dem.evaluate(state, k_stage, contacts, bodies, options, True, sample, sensing, probe)
        if sample:
            deepest = max(deepest, probe.worst[0])
        status = dem.record_step(state, step, at, schedule, probe, outputs)
        if status != dem.DONE:
            return status, step, deepest
        if at_end:
            return dem.DONE, step, deepest

        if threaded:
            _first_threaded(state, k_stage, acc, stage, half)
        else:
            for k in range(total):
                acc[k] = k_stage[k]
                stage[k] = state[k] + half * k_stage[k]
        for coefficient in (half, dt):  # stages 2 and 3: acc += 2 k, stage = y_n + c k
            if threaded:
                parallel.evaluate(stage, k_stage, contacts, bodies, options, False, False,
                                  sensing, probe, incidence, scratch)
            else:
                dem.evaluate(stage, k_stage, contacts, bodies, options, False, False, sensing,
                             probe)
            if threaded:
                _middle_threaded(state, k_stage, acc, stage, coefficient)
            else:
                for k in range(total):
                    acc[k] += 2.0 * k_stage[k]
                    stage[k] = state[k] + coefficient * k_stage[k]
        if threaded:
            parallel.evaluate(stage, k_stage, contacts, bodies, options, False, False, sensing,
                              probe, incidence, scratch)
        else:
            dem.evaluate(stage, k_stage, contacts, bodies, options, False, False, sensing, probe)
        if threaded:
            _last_threaded(state, k_stage, acc, sixth)
        else:
            for k in range(total):
                state[k] = state[k] + sixth * (acc[k] + k_stage[k])
        step += 1


# this loop compiles in dem's, law's and parallel's kernels: its cache must follow those files
_jit.stamp_with_sources(globals(), dem, law, plastic, parallel, _jit, sys.modules[__name__])
