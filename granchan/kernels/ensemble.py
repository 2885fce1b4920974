"""RK4 for B runs at once that share a packing topology, the run index innermost.

Every field block is its own C-contiguous (rows, B) array, the run ("lane")
index last, so that the inner loop over lanes of the contact law
(:func:`law.pair_law` / :func:`law.wall_law` with ``branch_free``) is a
straight-line, unit-stride loop that LLVM vectorizes (packed sqrt, divide:
tests/test_simulate_many.py). What makes it vectorize (docs/kernels.md):

- the lane loops live in non-parallel kernels (:mod:`lane_law` for the
  contacts, :mod:`lanes` for the RK4 combination) that take each field block
  as its own array and are compiled with Numba's ``noalias`` flag
  (:func:`_jit.jit_noalias`), over unsigned lane indices;
- the batch width is a runtime value (a compile-time width gets the loop
  fully unrolled and then not vectorized);
- a contact open in some lanes is not skipped there: the law clamps its
  sqrt/division arguments and selects zeros, so every lane does the same
  arithmetic (a contact open in every lane of a chunk is skipped, as the
  scalar kernel skips it).

Each lane does exactly what the scalar :func:`granchan.kernels.rk4.integrate`
does, in the same order, so its numbers are the scalar run's bit for bit
(an open contact adds exact zeros; the sums start at +0.0 and so never meet
-0.0). Lanes are split into chunks ``bounds[k]:bounds[k + 1]``, each chunk's
whole time loop on its own thread (:func:`integrate_chunk`). A chunk returns
REBUILD when one of its running lanes has moved half a skin from its
reference (where its own lists were last built; the caller then rebuilds
the shared lists, the union of every lane's own lists), and the other chunks
pause at their next step, so that all go on again together on their threads;
a lane that goes unstable stops alone: its status and step are recorded and
it is no longer sampled, checked or written, while the other lanes go on.
"""

import sys
from collections import namedtuple

import numpy as np
from granchan.kernels import _jit, dem, lane_law, lanes, law
from granchan.kernels._jit import jit

RUNNING = lanes.RUNNING  # a lane's status while it runs, and a chunk's

# The integrated state of B lanes: x, y, vx, vy, angle, omega (N, B);
# pair_slip (P, B); wall_slip (Q, B); ledger (4, B) (D_n, D_t, D_c, W_K)
Fields = namedtuple("Fields", ["x", "y", "vx", "vy", "angle", "omega", "pair_slip",
                               "wall_slip", "ledger"])
# One coefficient per contact and lane, each (P, B) or (Q, B) (model.contact rows)
LawRows = namedtuple("LawRows", ["hertz", "k_coef", "cn_coef", "ct_coef", "mu"])
# What the lanes share: pair_i, pair_j (P,), wall_of, wall_particle (Q,), radius,
# mass, inertia (N,), wall_point, wall_normal (W, 2), sensor_slot (N,), x0 (N,)
Topology = namedtuple("Topology", ["pair_i", "pair_j", "wall_of", "wall_particle", "radius",
                                   "mass", "inertia", "wall_point", "wall_normal",
                                   "sensor_slot", "x0"])
# Per lane, the lane index first (each lane's block is the single run's array):
# sensor_force (B, Ts, S), energy (B, Ts, N_ENERGY), position, velocity
# (B, T, N, 2), angle, omega (B, T, N), initial_energy (B,)
LaneOutputs = namedtuple("LaneOutputs", ["sensor_force", "energy", "position", "velocity",
                                         "angle", "omega", "initial_energy"])
# Per lane: status (B,) int64 (RUNNING or a dem code), stopped (B,) int64 the
# step it stopped at, deepest (B,) the largest overlap / R sampled so far
Lanes = namedtuple("Lanes", ["status", "stopped", "deepest"])


LINE_LANES = 8  # lanes (float64) per 64-byte cache line


def zeros(shape):
    """np.zeros whose data starts on a cache line: with chunk bounds at multiples of
    LINE_LANES and a width that is one too, two threads' chunks share no cache line
    (each row of a (rows, B) block would otherwise share one at the boundary)."""
    count = int(np.prod(shape))
    buffer = np.zeros(count + LINE_LANES)
    start = (-buffer.ctypes.data % 64) // 8
    return buffer[start:start + count].reshape(shape)


def chunk_bounds(width, chunks):
    """Lane bounds of ``chunks`` near-equal chunks, at multiples of LINE_LANES where
    every chunk keeps at least one line."""
    if width >= chunks * LINE_LANES:
        lines = -(-width // LINE_LANES)
        bounds = [min(width, LINE_LANES * (k * lines // chunks)) for k in range(chunks + 1)]
    else:
        bounds = [round(k * width / chunks) for k in range(chunks + 1)]
    return np.array(bounds, np.int64)


def new_fields(n, n_pairs, n_wall, width):
    """Zeroed :data:`Fields` for ``width`` lanes."""
    return Fields(*(zeros((n, width)) for _ in range(6)), zeros((n_pairs, width)),
                  zeros((n_wall, width)), zeros((4, width)))


# Per-lane sums of one evaluation, each (B,): the four ledger rates, PE, E_s,
# the largest overlap / R; front, back (S, B) sensor sums; pair_fx (P, B) the
# pairs' x-forces (for the sensors); overlap (B,) the contact loops' scratch;
# kinetic, rotation (B,) a sample's KE and rotational KE (lanes.energies)
Probe = namedtuple("Probe", ["rate_dn", "rate_dt", "rate_dc", "rate_wk", "elastic", "spring",
                             "worst", "front", "back", "pair_fx", "overlap", "kinetic",
                             "rotation"])


def new_probe(n_pairs, n_sensors, width):
    """Zeroed :data:`Probe` scratch for ``width`` lanes."""
    return Probe(*(zeros(width) for _ in range(7)), zeros((n_sensors, width)),
                 zeros((n_sensors, width)), zeros((n_pairs, width)), zeros(width),
                 zeros(width), zeros(width))


@jit(inline="always")
def _pairs(lo, hi, src, dst, rows, topology, options, truncate, probe):
    """Every pair contact's law for lanes lo:hi, added to dst and the probe sums."""
    lane_law.pairs(lo, hi, topology.pair_i, topology.pair_j, topology.radius, options[0],
                   options[1], truncate, src[0], src[1], src[2], src[3], src[5], src[6],
                   src[8], dst[2], dst[3], dst[5], dst[6], rows[0], rows[1], rows[2], rows[3],
                   rows[4], probe[0], probe[1], probe[2], probe[3], probe[4], probe[5],
                   probe[6], probe[10], probe[9])


@jit(inline="always")
def _walls(lo, hi, src, dst, rows, topology, options, truncate, probe):
    """Every wall contact's law for lanes lo:hi, added to dst and the probe sums."""
    lane_law.walls(lo, hi, topology.wall_of, topology.wall_particle, topology.radius,
                   topology.wall_point, topology.wall_normal, options[0], options[1],
                   truncate, src[0], src[1], src[2], src[3], src[5], src[7], src[8], dst[2],
                   dst[3], dst[5], dst[7], rows[0], rows[1], rows[2], rows[3], rows[4],
                   probe[0], probe[1], probe[2], probe[3], probe[4], probe[5], probe[6],
                   probe[10])


@jit(inline="always")
def _evaluate(lo, hi, src, dst, pair_rows, wall_rows, topology, options, truncate, probe):
    """:func:`dem.evaluate` for lanes lo:hi (sensor sums: :func:`lanes.sensors`)."""
    lanes.clear(lo, hi, dst[0], dst[1], dst[2], dst[3], dst[4], dst[5], src[2], src[3], src[5])
    rate_dn = probe[0]
    rate_dt = probe[1]
    rate_dc = probe[2]
    rate_wk = probe[3]
    elastic = probe[4]
    spring = probe[5]
    worst = probe[6]
    for b in range(lo, hi):
        rate_dn[b] = 0.0
        rate_dt[b] = 0.0
        rate_dc[b] = 0.0
        rate_wk[b] = 0.0
        elastic[b] = 0.0
        spring[b] = 0.0
        worst[b] = 0.0
    _pairs(lo, hi, src, dst, pair_rows, topology, options, truncate, probe)
    _walls(lo, hi, src, dst, wall_rows, topology, options, truncate, probe)
    lanes.accelerations(lo, hi, dst[2], dst[3], dst[5], topology.mass, topology.inertia)
    dledger = dst[8]
    for b in range(lo, hi):
        dledger[0, b] = rate_dn[b]
        dledger[1, b] = rate_dt[b]
        dledger[2, b] = rate_dc[b]
        dledger[3, b] = rate_wk[b]


@jit(inline="always")
def _rebuild_asked(chunk_status):
    """Has a chunk stopped for a rebuild? The others then pause at their next step
    (their lanes not due, their lists unchanged: the same numbers), so that all
    chunks go on together on their threads after it, not the one that asked alone."""
    for k in range(chunk_status.shape[0]):
        if chunk_status[k] == dem.REBUILD:
            return True
    return False


@jit
def integrate_chunk(k, chunk_status, lo, hi, step, state, k_stage, acc, stage, pair_rows,
                    wall_rows, topology, options, schedule, reference_x, reference_y, outputs,
                    lane_state, probe):
    """rk4.integrate for chunk k (lanes lo:hi) from ``step``; returns the step reached and
    sets chunk_status[k] (DONE, or REBUILD: to run again after a rebuild).

    state, k_stage, acc, stage: :data:`Fields` (the last three scratch);
    pair_rows, wall_rows: :data:`LawRows`; topology: :data:`Topology`;
    options: dem.LawOptions; schedule: dem.Schedule (its step_end for all
    chunks); reference_x, reference_y (N, B): positions when the lists were
    built; outputs: :data:`LaneOutputs`; lane_state: :data:`Lanes`; probe:
    scratch (:func:`new_probe`). The chunks of a batch run at once, each in
    its own thread (granchan.ensemble; this kernel releases the GIL): a chunk
    that stops to rebuild sets REBUILD, and every other chunk then pauses at
    its next step (REBUILD too, with no lane due). One thread ran this faster
    than the ``prange`` kernel it replaced (docs/kernels.md); two threads in
    one process still scale poorly there, for a reason not found.
    """
    while True:
        at_end = step >= schedule.step_end
        if at_end and step < schedule.total_steps:
            chunk_status[k] = dem.DONE
            return step
        moved = 0.0 if at_end else lanes.moved_sq(lo, hi, state, reference_x, reference_y,
                                                  lane_state.status)
        if moved > schedule.half_skin_sq or (not at_end and _rebuild_asked(chunk_status)):
            chunk_status[k] = dem.REBUILD
            return step
        for stage_index in range(4):
            # stage 0's derivative goes straight into the RK4 sum acc
            source = state if stage_index == 0 else stage
            target = acc if stage_index == 0 else k_stage
            _evaluate(lo, hi, source, target, pair_rows, wall_rows, topology, options,
                      1 if stage_index == 0 else 0, probe)
            if stage_index == 0:
                if step % schedule.sensor_every == 0:
                    lanes.sensors(lo, hi, topology, probe)
                    lanes.energies(lo, hi, state[2], state[3], state[5], topology.mass,
                                   topology.inertia, probe[11], probe[12])
                running = lanes.record(lo, hi, step, state, topology, schedule, probe,
                                       outputs, lane_state)
                if running == 0 or at_end:
                    chunk_status[k] = dem.DONE
                    return step
            lanes.combine(lo, hi, stage_index, state, k_stage, acc, stage, schedule.dt)
        step += 1


# this kernel compiles in dem's, lanes' and law's: its cache must follow those files
_jit.stamp_with_sources(globals(), dem, lane_law, lanes, law, _jit, sys.modules[__name__])
