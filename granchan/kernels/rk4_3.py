"""The classical RK4 time loop in 3D (:func:`granchan.kernels.rk4.integrate` on the 3D state)."""

import sys

import numpy as np

from granchan.kernels import _jit, dem, dem3, law, law3, midpoint, neighbors, plastic, record3
from granchan.kernels._jit import jit
from granchan.kernels.dem import DONE, REBUILD


@jit
def integrate3(state, step, contacts, bodies, options, sensing, schedule, reference, outputs):
    """Advance the 3D ``state`` by classical RK4 (as :func:`granchan.kernels.rk4.integrate`)."""
    n, at, probe, position = dem3.loop_start3(state, contacts, bodies, outputs)
    off = dem3.no_midstep()
    stage = np.empty(at.total)
    acc = np.empty(at.total)
    k_stage = np.empty(at.total)
    deepest = 0.0
    dt = schedule.dt
    half = 0.5 * dt
    sixth = dt / 6.0
    total = at.total
    while True:
        at_end = step >= schedule.step_end
        if at_end and step < schedule.total_steps:
            return DONE, step, deepest
        if not at_end and neighbors.max_displacement_sq(position, reference) \
                > schedule.half_skin_sq:
            return REBUILD, step, deepest
        sample = step % schedule.sensor_every == 0
        record3.normalise_orientations(state, n, at)
        dem3.evaluate3(state, k_stage, contacts, bodies, options, True, sample, sensing, probe,
                  off)
        record3.orientation_rates(state, k_stage, n, at)
        if sample:
            deepest = max(deepest, probe.worst[0])
        status = record3.record_step3(state, step, at, schedule, probe, outputs)
        if status != DONE:
            return status, step, deepest
        if at_end:
            return DONE, step, deepest

        for k in range(total):
            acc[k] = k_stage[k]
            stage[k] = state[k] + half * k_stage[k]
        for coefficient in (half, dt):  # stages 2 and 3
            dem3.evaluate3(stage, k_stage, contacts, bodies, options, False, False, sensing, probe,
                      off)
            record3.orientation_rates(stage, k_stage, n, at)
            for k in range(total):
                acc[k] += 2.0 * k_stage[k]
                stage[k] = state[k] + coefficient * k_stage[k]
        dem3.evaluate3(stage, k_stage, contacts, bodies, options, False, False, sensing, probe,
                      off)
        record3.orientation_rates(stage, k_stage, n, at)
        for k in range(total):
            state[k] = state[k] + sixth * (acc[k] + k_stage[k])
        step += 1


# this loop compiles in dem3's and the law's kernels: its cache must follow those files
_jit.stamp_with_sources(globals(), neighbors, dem3, record3, law3, dem, law, plastic, midpoint,
                        _jit, sys.modules[__name__])
