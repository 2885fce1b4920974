"""Ensemble runs: many configs that share a packing topology, advanced together.

:func:`simulate_many` groups configs by what the ensemble kernel
(:mod:`granchan.kernels.ensemble`) needs them to share: the particles
(their number, sensors and the order of their initial x), the walls, the time step,
duration and sampling, the integrator (``solver.integrator``: RK4 batches run
:func:`granchan.kernels.ensemble.integrate`, velocity-Verlet batches
:func:`~granchan.kernels.ensemble.integrate_verlet`), the normal law (``contact.normal``:
a batch is all Hertz or all Thornton) and the two model switches ``contact.coulomb_normal_force``
and ``contact.torque_arm``; anything that only changes contact coefficients
or the initial state (damping, friction, tangential model, wall stiffness,
yield pressures, striker speed, precompression), and the radii, masses and
inertias (a material's density, a bead size, each member its own disorder of radii),
may differ. Each group of two or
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

A batch (:class:`granchan.ensemble_batch.Batch`) runs in chunks of about a quarter
second: progress after each, a ``stop`` read at each boundary, and checkpoints
through a ``store`` (:class:`granchan.io.checkpoint.BatchCheckpoints` in sweeps and
``granchan.simulate_many(checkpoint_dir=...)``) from which the same batch continues
bit for bit.
"""

from __future__ import annotations

import functools
import logging
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from typing import Callable, Sequence

import numba
import numpy as np

from granchan.ensemble_batch import Batch as _Batch
from granchan.errors import Interrupted
from granchan.kernels import ensemble
from granchan.model.config import Config
from granchan.model.geometry import Packing, build_packing, x0_ranks
from granchan.model.precompress import precompress
from granchan.run import Run
from granchan.simulation import ensemble_supported, law_options, simulate

log = logging.getLogger(__name__)


def simulate_many(configs: Sequence[Config], threads: int = 1, *,
                  say_alone: bool = True, stop: Callable[[], bool] | None = None,
                  store=None, progress: Callable[[float, int], None] | None = None,
                  packings: Sequence | None = None, sinks: Sequence | None = None) -> list[Run]:
    """One Run per config, in order (see the module docstring).

    say_alone: log (a warning on this module's logger) which configs run one by one
    and why; False where the caller has said so itself (a sweep, from its plan).

    threads: each group is split into up to this many batches (capped at Numba's
    thread count; at multiples of 8 members where each keeps 8, at least 2 members
    each), and the batches of all groups run on that many threads, each batch with
    lists and fields of its own (granchan.kernels.ensemble: one batch shared by two
    threads ran no faster than on one).

    stop() -> True (read at every chunk boundary, about 4 times a second, and between
    one-by-one members) stops every batch where it is: each is saved to ``store``
    (finished batches too) and :class:`~granchan.errors.Interrupted` is raised.
    store: batch checkpoints (:class:`granchan.io.checkpoint.BatchCheckpoints`, or any
    object with its ``load``/``save``/``discard`` and ``interval``): a batch whose
    members have a checkpoint there continues from it, bit for bit; it is saved every
    ``interval`` seconds and on ``stop``, and discarded when the batch has finished
    (and this call returns). progress(members done, members): after each chunk,
    counting a running batch's members by the share of their steps taken.
    packings: per config, (packing, precompressed packing) as a plan already built them
    (granchan.batch.groups), or None to build them here.
    sinks: per config, where its rows go as the batch runs
    (:class:`granchan.io.member_file.MemberFile`: ``start``, ``resume``,
    ``append_samples``, ``append_states``, ``take``, ``energy``, ``flush``), so a
    batch holds one chunk of rows, not the run, and its checkpoint holds none; the
    Runs returned then hold only their energy rows (a member that ran alone: all its
    rows, also handed to its sink). None: the rows in memory, in the Runs.
    """
    configs = list(configs)
    results: list[Run | None] = [None] * len(configs)
    reasons: list[str | None] = [alone_reason(config) for config in configs]
    groups: dict[tuple, list] = {}
    for index, config in enumerate(configs):
        given = packings[index] if packings is not None else None
        raw, packing = given if given is not None else (None, None)
        if raw is None:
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
    tally = _Tally(len(configs), progress)
    for index, config, raw, _ in alone:  # (on this thread: it may use Numba's pool)
        if stop is not None and stop():
            raise Interrupted(f"interrupted: {tally.finished} of {len(configs)} runs finished")
        results[index] = simulate(config, packing=raw)
        if sinks is not None:
            sinks[index].take(results[index])
        tally.add(1.0)
    run = functools.partial(_run_batch, stop=stop, store=store, tally=tally, sinks=sinks)
    if threads > 1 and len(batches) > 1:
        with ThreadPoolExecutor(min(threads, len(batches))) as pool:
            outcomes = list(pool.map(run, batches))
    else:
        outcomes = [run(members) for members in batches]
    if not all(done for _, done in outcomes):
        if store is not None:  # (the finished ones too: the rerun takes them as they are)
            for batch, _ in outcomes:
                store.save(batch.configs, *batch.saved())
        kept = " (every batch checkpointed)" if store is not None else ""
        raise Interrupted(f"interrupted: {tally.finished} of {len(configs)} runs finished"
                          f"{kept}")
    for members, (batch, _) in zip(batches, outcomes):
        for b, (index, *_) in enumerate(members):  # (streamed: one member's energy at a time)
            results[index] = batch.result(b, None if sinks is None else batch.sinks[b].energy())
        if store is not None:
            store.discard(batch.configs)
    return results


class _Tally:
    """Members done (a running batch's by the share of its steps), for ``progress``."""

    def __init__(self, total: int, progress):
        self.total, self.progress, self.finished = total, progress, 0
        self.done, self.shares, self.lock = 0.0, {}, threading.Lock()

    def add(self, members: float) -> None:
        with self.lock:
            self.done += members
            self.finished += int(members)
            self._report()

    def share(self, batch: "_Batch") -> None:
        with self.lock:
            self.shares[id(batch)] = batch.width * min(1.0, batch.step / batch.total_steps)
            self._report()

    def complete(self, batch: "_Batch") -> None:
        """A finished batch: all its members done (those that stopped early too)."""
        with self.lock:
            self.shares[id(batch)] = float(batch.width)
            self.finished += batch.width
            self._report()

    def _report(self) -> None:
        if self.progress is not None:
            self.progress(min(self.done + sum(self.shares.values()), self.total), self.total)


def _run_batch(members: list, *, stop=None, store=None, tally=None,
               sinks=None) -> tuple["_Batch", bool]:
    """A batch of members, (index, config, raw packing, packing) each, built on the thread
    that runs it, from ``store``'s checkpoint where it has one (its sinks keeping the
    rows it counts); (the batch, whether it finished) (not: ``stop`` said so)."""
    configs = [config for _, config, _, _ in members]
    packings = [packing for *_, packing in members]
    lane_sinks = None if sinks is None else [sinks[index] for index, *_ in members]
    batch = _Batch(configs, packings, lane_sinks)
    saved = store.load(configs) if store is not None else None
    if saved is not None:
        try:
            batch.restore(*saved)
            for sink, packing, (samples, states) in zip(lane_sinks or (), packings,
                                                        batch.lane_rows):
                sink.resume(packing, int(states), int(samples))
        except (KeyError, ValueError, OSError):  # not this batch's layout: start again
            batch, saved = _Batch(configs, packings, lane_sinks), None
    if saved is None:
        for sink, packing in zip(lane_sinks or (), packings):
            sink.start(packing)
    last = [time.monotonic()]

    def on_chunk(b):
        if tally is not None:
            tally.share(b)
        interval = getattr(store, "interval", 0)
        if interval > 0 and time.monotonic() - last[0] >= interval and not b.finished:
            store.save(configs, *b.saved())
            last[0] = time.monotonic()

    done = batch.run(stop, on_chunk)
    if done and tally is not None:
        tally.complete(batch)
    return batch, done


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
    # (radii, masses and inertias are each lane's own; the initial x only as ranks)
    arrays = [packing.wall_point, packing.wall_normal, np.asarray(packing.sensors),
              x0_ranks(packing)]
    if packing.wall_passes_striker is not None:
        arrays.append(np.asarray(packing.wall_passes_striker))
    shapes = tuple(a.shape for a in arrays)
    return ("batch", solver.integrator, config.contact.normal, solver.dt,
            int(round(solver.duration / solver.dt)), solver.sensor_every, solver.output_every,
            tuple(law_options(config)), shapes,
            b"".join(np.ascontiguousarray(a).tobytes() for a in arrays))
