"""RK4 (and velocity Verlet) for B runs at once that share a packing topology, the run
index innermost; Hertz or Thornton contacts (:data:`Plastic`).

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
  arithmetic (a contact open in every lane of the batch is skipped, as the
  scalar kernel skips it).

Each lane does exactly what the scalar :func:`granchan.kernels.rk4.integrate`
does, in the same order, so its numbers are the scalar run's bit for bit
(an open contact adds exact zeros; the sums start at +0.0 and so never meet
-0.0). :func:`integrate` returns REBUILD when one of the running lanes has
moved half a skin from its reference (where its own lists were last built;
the caller then rebuilds the shared lists, the union of every lane's own
lists); a lane that goes unstable stops alone: its status and step are
recorded and it is no longer sampled, checked or written, while the other
lanes go on.

Threads: a batch runs on one thread. granchan.ensemble gives each thread a
batch of its own (its members' own lists and fields), allocated with
:func:`zeros` on pages no other batch touches. Two threads sharing one
batch's (rows, B) blocks, each its own lanes of every row, ran no faster
than one (docs/kernels.md): each row's lines of the one thread sit next to
the other's, in the same pages.
"""

import itertools
import sys
from collections import namedtuple

import numpy as np
from granchan.kernels import (_jit, dem, lane_law, lane_verlet, lanes, law, midpoint, neighbors,
                              plastic)
from granchan.kernels._jit import jit, jit_borrowing

RUNNING = lanes.RUNNING  # a lane's status while it runs

# The integrated state of B lanes: x, y, vx, vy, angle, omega (N, B);
# pair_slip (P, B); wall_slip (Q, B); ledger (N_LEDGER, B) (D_n, D_t, D_c, W_K, W_p;
# W_p stays 0 in a Hertz batch, as in a Hertz single run)
Fields = namedtuple("Fields", ["x", "y", "vx", "vy", "angle", "omega", "pair_slip",
                               "wall_slip", "ledger"])
# One coefficient per contact and lane, each (P, B) or (Q, B) (model.contact rows)
LawRows = namedtuple("LawRows", ["hertz", "k_coef", "cn_coef", "ct_coef", "mu"])
# Thornton's per-contact state and columns, each (P, B) or (Q, B): history (the
# largest overlap so far [m], set at step start), d_y, F_y, k_p, c_r (model.contact
# rows' last four). A Hertz batch passes Plastic(None, ...) (:data:`HERTZ`): the lane
# loops are then compiled without Thornton's law (lane_law). The history is not
# integrated (its rate is 0: y + c * 0 = y for a history >= +0.0, so every RK4 stage
# reads the step-start history as the scalar kernel does); state and stages share it.
Plastic = namedtuple("Plastic", ["history", "yield_overlap", "yield_force", "plastic_slope",
                                 "recovery"])
HERTZ = Plastic(None, None, None, None, None)
# What the lanes share: pair_i, pair_j (P,), wall_of, wall_particle (Q,), wall_point,
# wall_normal (W, 2), sensor_slot (N,), x0 (N,) (the initial x's ranks: the sensors'
# front and back, the same for every lane); and each lane's own radius, mass, inertia
# (N, B) and half_skin_sq (B,) (the lists' rebuild test, its skin from its radii)
Topology = namedtuple("Topology", ["pair_i", "pair_j", "wall_of", "wall_particle", "radius",
                                   "mass", "inertia", "wall_point", "wall_normal",
                                   "sensor_slot", "x0", "half_skin_sq"])
# Per lane, the lane index first (each lane's block is the single run's array):
# sensor_force (B, Ts, S), energy (B, Ts, N_ENERGY), position, velocity
# (B, T, N, 2), angle, omega (B, T, N), initial_energy (B,)
LaneOutputs = namedtuple("LaneOutputs", ["sensor_force", "energy", "position", "velocity",
                                         "angle", "omega", "initial_energy"])
# Per lane: status (B,) int64 (RUNNING or a dem code), stopped (B,) int64 the
# step it stopped at, deepest (B,) the largest overlap / R sampled so far
Lanes = namedtuple("Lanes", ["status", "stopped", "deepest"])


LINE_LANES = 8  # lanes (float64) per 64-byte cache line
PAGE_BYTES = 4096  # (the hardware prefetchers stay within a page)


def zeros(shape, dtype=np.float64):
    """np.zeros on pages of its own: no other array shares a page with it (untouched
    pages of the padding cost no memory), so two threads' batches share no page and
    neither cache lines nor the prefetchers' streams pass from one thread's data to
    the other's. Within its first page the data start at one of 64 cache-line offsets
    in turn: blocks that all started on a page boundary would share cache sets, row
    for row (measured: 1.27 -> 1.75-2.18 s for a 64-run batch on one thread)."""
    size = int(np.prod(shape)) * np.dtype(dtype).itemsize
    shift = 64 * (next(_colours) % 64)
    buffer = np.zeros(size + shift + 2 * PAGE_BYTES, np.uint8)
    start = -buffer.ctypes.data % PAGE_BYTES + shift
    return buffer[start:start + size].view(dtype).reshape(shape)


_colours = itertools.count()


def aligned(array):
    """A copy of ``array`` in :func:`zeros` memory."""
    copy = zeros(array.shape)
    copy[...] = array
    return copy


def chunk_bounds(width, chunks):
    """Bounds of ``chunks`` near-equal parts of ``width`` lanes, at multiples of LINE_LANES
    where every part keeps at least one line (whole vectors: no remainder loops)."""
    if width >= chunks * LINE_LANES:
        lines = -(-width // LINE_LANES)
        bounds = [min(width, LINE_LANES * (k * lines // chunks)) for k in range(chunks + 1)]
    else:
        bounds = [round(k * width / chunks) for k in range(chunks + 1)]
    return np.array(bounds, np.int64)


def new_fields(n, n_pairs, n_wall, width):
    """Zeroed :data:`Fields` for ``width`` lanes."""
    return Fields(*(zeros((n, width)) for _ in range(6)), zeros((n_pairs, width)),
                  zeros((n_wall, width)), zeros((dem.N_LEDGER, width)))


# Per-lane sums of one evaluation, each (B,): four ledger rates, PE, E_s,
# the largest overlap / R; front, back (S, B) sensor sums; pair_fx (P, B) the
# pairs' x-forces (for the sensors); overlap (B,) the contact loops' scratch;
# kinetic, rotation (B,) a sample's KE and rotational KE (lanes.energies);
# rate_pl (B,) the plastic work rate W_p' (0 in a Hertz batch)
Probe = namedtuple("Probe", ["rate_dn", "rate_dt", "rate_dc", "rate_wk", "elastic", "spring",
                             "worst", "front", "back", "pair_fx", "overlap", "kinetic",
                             "rotation", "rate_pl"])


def new_probe(n_pairs, n_sensors, width):
    """Zeroed :data:`Probe` scratch for ``width`` lanes."""
    return Probe(*(zeros(width) for _ in range(7)), zeros((n_sensors, width)),
                 zeros((n_sensors, width)), zeros((n_pairs, width)), zeros(width),
                 zeros(width), zeros(width), zeros(width))


@jit(inline="always")
def _pairs(lo, hi, src, dst, rows, plastic, topology, options, truncate, probe, mid):
    """Every pair contact's law for lanes lo:hi, added to dst and the probe sums."""
    lane_law.pairs(lo, hi, topology.pair_i, topology.pair_j, topology.radius, options[0],
                   options[1], truncate, src[0], src[1], src[2], src[3], src[5], src[6],
                   src[8], dst[2], dst[3], dst[5], dst[6], rows[0], rows[1], rows[2], rows[3],
                   rows[4], plastic[0], plastic[1], plastic[2], plastic[3], plastic[4],
                   probe[0], probe[1], probe[2], probe[3], probe[13], probe[4], probe[5],
                   probe[6], probe[10], probe[9], mid[0], mid[1], mid[2], mid[3], mid[4])


@jit(inline="always")
def _walls(lo, hi, src, dst, rows, plastic, topology, options, truncate, probe, mid):
    """Every wall contact's law for lanes lo:hi, added to dst and the probe sums."""
    lane_law.walls(lo, hi, topology.wall_of, topology.wall_particle, topology.radius,
                   topology.wall_point, topology.wall_normal, options[0], options[1],
                   truncate, src[0], src[1], src[2], src[3], src[5], src[7], src[8], dst[2],
                   dst[3], dst[5], dst[7], rows[0], rows[1], rows[2], rows[3], rows[4],
                   plastic[0], plastic[1], plastic[2], plastic[3], plastic[4], probe[0],
                   probe[1], probe[2], probe[3], probe[13], probe[4], probe[5], probe[6],
                   probe[10], mid[0], mid[1], mid[2], mid[3], mid[5])


# RK4's (no) mid-step update of an evaluation: lane_law.pairs / walls prune it by type
NO_MIDSTEP = (0.0, None, None, None, None, None)


@jit(inline="always")
def _evaluate(lo, hi, src, dst, pair_rows, wall_rows, pair_plastic, wall_plastic, topology,
              options, truncate, probe, mid):
    """:func:`dem.evaluate` for lanes lo:hi (sensor sums: :func:`lanes.sensors`); ``mid``
    (dt, hvx, hvy, homega, pair_before, wall_before): Verlet's mid-step slip update,
    fused into the contact loops (:data:`NO_MIDSTEP`: none)."""
    lanes.clear(lo, hi, dst[0], dst[1], dst[2], dst[3], dst[4], dst[5], src[2], src[3], src[5])
    rate_dn, rate_dt, rate_dc, rate_wk = probe[0], probe[1], probe[2], probe[3]
    elastic, spring, worst, rate_pl = probe[4], probe[5], probe[6], probe[13]
    for b in range(lo, hi):
        rate_dn[b] = 0.0
        rate_dt[b] = 0.0
        rate_dc[b] = 0.0
        rate_wk[b] = 0.0
        rate_pl[b] = 0.0
        elastic[b] = 0.0
        spring[b] = 0.0
        worst[b] = 0.0
    _pairs(lo, hi, src, dst, pair_rows, pair_plastic, topology, options, truncate, probe, mid)
    _walls(lo, hi, src, dst, wall_rows, wall_plastic, topology, options, truncate, probe, mid)
    lanes.accelerations(lo, hi, dst[2], dst[3], dst[5], topology.mass, topology.inertia)
    dledger = dst[8]
    for b in range(lo, hi):
        dledger[0, b] = rate_dn[b]
        dledger[1, b] = rate_dt[b]
        dledger[2, b] = rate_dc[b]
        dledger[3, b] = rate_wk[b]
        dledger[4, b] = rate_pl[b]


@jit_borrowing
def integrate(step, state, k_stage, acc, stage, pair_rows, wall_rows, pair_plastic,
              wall_plastic, topology, options, schedule, reference_x, reference_y, outputs,
              lane_state, probe):
    """rk4.integrate for every lane of a batch from ``step``; returns (DONE or REBUILD, the
    step reached). REBUILD: a running lane has moved half a skin since its reference;
    rebuild the lists and call again from the step returned.

    state, k_stage, acc, stage: :data:`Fields` (the last three scratch);
    pair_rows, wall_rows: :data:`LawRows`; pair_plastic, wall_plastic: :data:`Plastic`
    (:data:`HERTZ` for a Hertz batch; the histories updated in place); topology:
    :data:`Topology`;
    options: dem.LawOptions; schedule: dem.Schedule; reference_x, reference_y
    (N, B): positions when the lists were built; outputs: :data:`LaneOutputs`;
    lane_state: :data:`Lanes`; probe: scratch (:func:`new_probe`). Releases
    the GIL, so batches run on threads at once (granchan.ensemble).
    """
    lo = 0
    hi = state[0].shape[1]
    while True:
        at_end = step >= schedule.step_end
        if at_end and step < schedule.total_steps:
            return dem.DONE, step
        if not at_end and lanes.past_skin(lo, hi, state, reference_x, reference_y,
                                          lane_state.status, topology.half_skin_sq):
            return dem.REBUILD, step
        for stage_index in range(4):
            # stage 0's derivative goes straight into the RK4 sum acc
            source = state if stage_index == 0 else stage
            target = acc if stage_index == 0 else k_stage
            _evaluate(lo, hi, source, target, pair_rows, wall_rows, pair_plastic,
                      wall_plastic, topology, options, 1 if stage_index == 0 else 0, probe,
                      NO_MIDSTEP)
            if stage_index == 0:
                if step % schedule.sensor_every == 0:
                    lanes.sensors(lo, hi, topology, probe)
                    lanes.energies(lo, hi, state[2], state[3], state[5], topology.mass,
                                   topology.inertia, probe[11], probe[12])
                running = lanes.record(lo, hi, step, state, topology, schedule, probe,
                                       outputs, lane_state)
                if running == 0 or at_end:
                    return dem.DONE, step
            lanes.combine(lo, hi, stage_index, state, k_stage, acc, stage, schedule.dt)
        step += 1


# Velocity Verlet's carry between steps (and calls, and list rebuilds): the last
# evaluation's accelerations ax, ay, alpha (N, B) and ledger rates (N_LEDGER, B)
VerletCarry = namedtuple("VerletCarry", ["ax", "ay", "alpha", "rates"])
# Verlet's scratch: half-step velocities hvx, hvy, homega (N, B); the slips before the
# evaluation's truncation, pair_before (P, B), wall_before (Q, B); the truncation's
# extra D_c' and W_K' per lane, extra_dc, extra_wk (B,)
VerletScratch = namedtuple("VerletScratch", ["hvx", "hvy", "homega", "pair_before",
                                             "wall_before", "extra_dc", "extra_wk"])


def new_verlet_carry(n, width):
    """Zeroed :data:`VerletCarry` for ``width`` lanes."""
    return VerletCarry(zeros((n, width)), zeros((n, width)), zeros((n, width)),
                       zeros((dem.N_LEDGER, width)))


def new_verlet_scratch(n, n_pairs, n_wall, width):
    """Zeroed :data:`VerletScratch` for ``width`` lanes."""
    return VerletScratch(zeros((n, width)), zeros((n, width)), zeros((n, width)),
                         zeros((n_pairs, width)), zeros((n_wall, width)), zeros(width),
                         zeros(width))


@jit_borrowing
def integrate_verlet(step, state, deriv, carry, scratch, pair_rows, wall_rows, pair_plastic,
                     wall_plastic, topology, options, schedule, reference_x, reference_y,
                     outputs, lane_state, probe):
    """verlet.integrate for every lane of a batch from ``step``; returns (DONE or REBUILD,
    the step reached), as :func:`integrate`. deriv: a :data:`Fields` scratch; carry:
    :data:`VerletCarry` (filled at step 0, kept between calls); scratch:
    :data:`VerletScratch`; the rest as :func:`integrate`. Each step is verlet.integrate's,
    in its order (lane_verlet), so every lane is its single run bit for bit.
    """
    lo = 0
    hi = state[0].shape[1]
    dt = schedule.dt
    half = 0.5 * dt
    ledger = state[8]
    dledger = deriv[8]
    rates = carry[3]
    pair_before = scratch[3]
    wall_before = scratch[4]
    extra_dc = scratch[5]
    extra_wk = scratch[6]
    midstep = (dt, scratch[0], scratch[1], scratch[2], pair_before, wall_before)
    if step == 0:
        # (no mid-step at the initial state: the loop's arguments with dt 0, so that the
        # batch compiles one contact loop, not RK4's too)
        _evaluate(lo, hi, state, deriv, pair_rows, wall_rows, pair_plastic, wall_plastic,
                  topology, options, 1, probe,
                  (0.0, scratch[0], scratch[1], scratch[2], pair_before, wall_before))
        lane_verlet.keep(lo, hi, deriv[2], deriv[3], deriv[5], dledger, carry[0], carry[1],
                         carry[2], rates)
        lanes.sensors(lo, hi, topology, probe)
        lanes.energies(lo, hi, state[2], state[3], state[5], topology.mass, topology.inertia,
                       probe[11], probe[12])
        if lanes.record(lo, hi, 0, state, topology, schedule, probe, outputs,
                        lane_state) == 0:
            return dem.DONE, step
    kicked = False  # the step's kick and drift already done by the last correction
    while step < schedule.step_end:
        if not kicked:
            if lanes.past_skin(lo, hi, state, reference_x, reference_y, lane_state.status,
                               topology.half_skin_sq):
                return dem.REBUILD, step
            lane_verlet.kick_drift(lo, hi, dt, state[0], state[1], state[2], state[3],
                                   state[4], state[5], carry[0], carry[1], carry[2],
                                   scratch[0], scratch[1], scratch[2])
        lane_verlet.half_ledger(lo, hi, half, ledger, rates)
        # (each contact's mid-step slip update, then its law: one pass)
        _evaluate(lo, hi, state, deriv, pair_rows, wall_rows, pair_plastic, wall_plastic,
                  topology, options, 1, probe, midstep)
        # (the truncation's rates at the corrected velocities, before they are written)
        lane_verlet.truncation_pairs(lo, hi, half, topology.pair_i, topology.pair_j,
                                     topology.radius, state[0], state[1], scratch[0],
                                     scratch[1], deriv[2], deriv[3], state[6], pair_before,
                                     deriv[6], pair_rows[1], extra_dc, extra_wk)
        lane_verlet.truncation_walls(lo, hi, half, topology.wall_of, topology.wall_particle,
                                     topology.radius, topology.wall_point,
                                     topology.wall_normal, state[0], state[1], scratch[0],
                                     scratch[1], deriv[2], deriv[3], state[7], wall_before,
                                     deriv[7], wall_rows[1], extra_dc, extra_wk)
        lane_verlet.close_ledger(lo, hi, half, ledger, dledger, rates, extra_dc, extra_wk)
        step += 1
        # the next step's kick fused with this correction where nothing reads the
        # corrected state (verlet.integrate's rule): no sample or output, no rebuild next
        kicked = (step < schedule.step_end and step % schedule.sensor_every != 0
                  and step % schedule.output_every != 0
                  and not lanes.past_skin(lo, hi, state, reference_x, reference_y,
                                          lane_state.status, topology.half_skin_sq))
        lane_verlet.correct(lo, hi, dt, 1 if kicked else 0, state[0], state[1], state[2],
                            state[3], state[4], state[5], deriv[2], deriv[3], deriv[5],
                            carry[0], carry[1], carry[2], scratch[0], scratch[1], scratch[2])
        if kicked:
            continue
        if step % schedule.sensor_every == 0:
            lanes.sensors(lo, hi, topology, probe)
            lanes.energies(lo, hi, state[2], state[3], state[5], topology.mass,
                           topology.inertia, probe[11], probe[12])
        if lanes.record(lo, hi, step, state, topology, schedule, probe, outputs,
                        lane_state) == 0:
            return dem.DONE, step
    return dem.DONE, step


# these kernels compile in dem's, lanes' and law's: their cache must follow those files
_jit.stamp_with_sources(globals(), dem, lane_law, lane_verlet, lanes, law, midpoint, neighbors,
                        plastic, _jit, sys.modules[__name__])
