"""The classical RK4 time loop (the paper's integrator), in 2D and in 3D.

The velocity-Verlet loop (:mod:`granchan.kernels.verlet`) calls the same
force evaluations. One loop serves both dimensions: :func:`_time_loop` builds
it for a 2D state (:mod:`granchan.kernels.dem`: :data:`integrate`) and for a
3D one (:mod:`granchan.kernels.dem3`: :data:`integrate3`). ``space`` is a
closure constant of each, so Numba prunes the other dimension's branches
before it types the loop: a 2D run compiles no 3D code, and each has a cache
of its own. The stage updates are written out in the loop: a Numba helper
that takes arrays, even inlined, counts references on every call, which cost
15-25% of a small run's step here.
"""

import sys

import numpy as np
from granchan.kernels import _jit, dem, dem3, law, law3, midpoint, neighbors, plastic, record3
from granchan.kernels._jit import jit


def _time_loop(space):
    """The RK4 loop of a ``space``-dimensional state (2 or 3), a dispatcher of its own."""

    def integrate(state, step, contacts, bodies, options, sensing, schedule, reference,
                  outputs):
        """Advance ``state`` by classical RK4 from ``step`` towards schedule.step_end (fixed dt).

        Order within a step: (1) if any particle moved more than half the skin
        since the contact lists were built (``reference`` (N, 2) or (N, 3)),
        return REBUILD; (2) stage-1 evaluation at y_n (in 3D the orientations
        first normalised), which first truncates Coulomb springs and resets
        opened contacts, then, on sample steps, records sensor forces and the
        energy ledger (and checks stability) and, on output steps, the state;
        (3) stages 2-4 and the RK4 update. After the last step of the run
        (step == total_steps) the final state is sampled the same way.

        Returns (status, step reached, largest overlap / R over the samples).
        """
        # (One function past 80 lines on purpose: splitting its loops into helpers
        # that take arrays makes Numba count references on every call, measured
        # at 15-25% of a small run's step; see kernels/rk4.py.)
        if space == 2:
            n, at, probe, position = dem.loop_start(state, contacts, bodies, outputs)
            off = 0  # (3D's Midstep: unused in 2D)
        else:
            n, at, probe, position = dem3.loop_start3(state, contacts, bodies, outputs)
            off = dem3.no_midstep()
        # no copy of the step's start: state is y_n until the last update (stages 2-4
        # evaluate ``stage``; only stage 1's truncation writes state, before any use)
        stage = np.empty(at.total)
        acc = np.empty(at.total)
        k_stage = np.empty(at.total)
        none = np.empty(0)  # (no mid-step slip update: that is Verlet's)
        # the evaluations' flags as run-time bools: one signature of each evaluation for
        # every stage and both loops (literal True/False would compile one per pattern)
        yes = np.bool_(True)
        no = np.bool_(False)
        deepest = 0.0
        dt = schedule.dt
        half = 0.5 * dt
        sixth = dt / 6.0
        total = at.total
        while True:
            at_end = step >= schedule.step_end
            if at_end and step < schedule.total_steps:
                return dem.DONE, step, deepest
            if not at_end and neighbors.max_displacement_sq(position, reference) \
                    > schedule.half_skin_sq:
                return dem.REBUILD, step, deepest
            sample = step % schedule.sensor_every == 0
            if space == 2:
                dem.evaluate(state, k_stage, contacts, bodies, options, yes, sample, sensing,
                             probe, 0.0, none, none)
            else:
                record3.normalise_orientations(state, n, at)
                dem3.evaluate3(state, k_stage, contacts, bodies, options, yes, sample,
                               sensing, probe, off)
                record3.orientation_rates(state, k_stage, n, at)
            if sample:
                deepest = max(deepest, probe.worst[0])
            if space == 2:
                status = dem.record_step(state, step, at, schedule, probe, outputs)
            else:
                status = record3.record_step3(state, step, at, schedule, probe, outputs)
            if status != dem.DONE:
                return status, step, deepest
            if at_end:
                return dem.DONE, step, deepest

            for k in range(total):
                acc[k] = k_stage[k]
                stage[k] = state[k] + half * k_stage[k]
            for coefficient in (half, dt):  # stages 2 and 3: acc += 2 k, stage = y_n + c k
                if space == 2:
                    dem.evaluate(stage, k_stage, contacts, bodies, options, no, no,
                                 sensing, probe, 0.0, none, none)
                else:
                    dem3.evaluate3(stage, k_stage, contacts, bodies, options, no, no,
                                   sensing, probe, off)
                    record3.orientation_rates(stage, k_stage, n, at)
                for k in range(total):
                    acc[k] += 2.0 * k_stage[k]
                    stage[k] = state[k] + coefficient * k_stage[k]
            if space == 2:
                dem.evaluate(stage, k_stage, contacts, bodies, options, no, no, sensing,
                             probe, 0.0, none, none)
            else:
                dem3.evaluate3(stage, k_stage, contacts, bodies, options, no, no,
                               sensing, probe, off)
                record3.orientation_rates(stage, k_stage, n, at)
            for k in range(total):
                state[k] = state[k] + sixth * (acc[k] + k_stage[k])
            step += 1

    integrate.__qualname__ = "integrate" if space == 2 else "integrate3"  # (its cache's name)
    return jit(integrate)


integrate = _time_loop(2)
integrate3 = _time_loop(3)

# this loop compiles in dem's, dem3's and the laws' kernels: its cache must follow those files
_jit.stamp_with_sources(globals(), neighbors, dem, dem3, record3, law, law3, midpoint, plastic,
                        _jit, sys.modules[__name__])
