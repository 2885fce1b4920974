"""What a force evaluation spends on the contact law: the law's own cost per touching
contact, and how many contacts touch in the paper's run.

Prints (1) the cost of ``law.pair_law`` per touching contact, scalar (the single-run
kernels' branchy law) and branch-free in a vectorized loop (the ensemble lanes' law),
timed over --contacts random touching pairs of steel beads (overlaps of 0.1-5 um) with
CPU time, best of --repeat; (2) for configs/hex121.toml (the 1-2-1 channel of the paper's
Fig 6), the beads, the candidate pairs and wall contacts in its lists, and the contacts
touching per bead over its 401 saved states of the 2 ms run (``output.contacts``); (3) the
law's share of one RK4 evaluation per bead that this implies, given --evaluation ns (a
quarter of the RK4 marginal cost per bead-step of benchmarks/marginal.py).

    python benchmarks/law.py [--contacts 4096] [--repeat 5] [--evaluation 31]
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numba
import numpy as np

from granchan.kernels import law
from granchan.model.config import load_config
from granchan.simulation import prepare, simulate

CONFIG = Path(__file__).resolve().parents[1] / "configs" / "hex121.toml"


@numba.njit
def _scalar(dx, dy, rv, om, coef, reps):
    total = 0.0
    for _ in range(reps):
        for c in range(dx.shape[0]):
            r = law.pair_law(dx[c], dy[c], rv[c], -rv[c], om[c], -om[c], 1e-9, 0.0, 0.0025,
                             0.0025, coef[0], coef[1], coef[2], coef[3], coef[4], math.inf,
                             0.0, 0.0, 0.0, True, True, False, False, False)
            total += r[2] + r[4]
    return total


@numba.njit
def _lanes(dx, dy, rv, om, coef, reps, out):
    for _ in range(reps):
        for c in range(np.uint64(dx.shape[0])):
            r = law.pair_law(dx[c], dy[c], rv[c], -rv[c], om[c], -om[c], 1e-9, 0.0, 0.0025,
                             0.0025, coef[0], coef[1], coef[2], coef[3], coef[4], math.inf,
                             0.0, 0.0, 0.0, True, True, False, True, False)
            out[c] += r[2] + r[4]


def law_cost(contacts: int, repeat: int) -> tuple[float, float]:
    """(scalar, branch-free lanes) ns per touching contact."""
    rng = np.random.default_rng(1)
    dist = 0.005 - rng.uniform(1e-7, 5e-6, contacts)  # 5 mm beads, overlaps 0.1-5 um
    angle = rng.uniform(0.0, 2.0 * np.pi, contacts)
    dx, dy = dist * np.cos(angle), dist * np.sin(angle)
    rv, om = rng.normal(0.0, 0.1, contacts), rng.normal(0.0, 10.0, contacts)
    coef = np.array([1.5e10, 1e9, 1e3, 1e3, 0.1])  # A, K_coef, c_n, c_t, mu
    out = np.zeros(contacts)
    _scalar(dx, dy, rv, om, coef, 1)
    _lanes(dx, dy, rv, om, coef, 1, out)
    reps = max(1, 2_000_000 // contacts)
    best = [math.inf, math.inf]
    for _ in range(repeat):
        start = time.process_time()
        _scalar(dx, dy, rv, om, coef, reps)
        best[0] = min(best[0], time.process_time() - start)
        start = time.process_time()
        _lanes(dx, dy, rv, om, coef, reps, out)
        best[1] = min(best[1], time.process_time() - start)
    return tuple(b / reps / contacts * 1e9 for b in best)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--contacts", type=int, default=4096)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--evaluation", type=float, default=31.0,
                        help="[ns] one RK4 evaluation per bead (marginal.py's RK4 / 4)")
    args = parser.parse_args(argv)
    scalar, lanes = law_cost(args.contacts, args.repeat)
    print(f"law.pair_law per touching contact: scalar {scalar:.2f} ns, "
          f"branch-free lanes {lanes:.2f} ns (CPU time, best of {args.repeat})")
    config = load_config(CONFIG)
    lists = prepare(config).contacts
    run = simulate(config.with_overrides({"output.contacts": True}))
    packing = run.packing
    n = packing.size
    pairs = np.diff(run.contacts.offset) / n  # (bead-bead contacts only)
    point = packing.wall_point.reshape(-1, 2)
    normal = packing.wall_normal.reshape(-1, 2)
    # bead-wall overlaps R - (s - p).n of every saved state, bead and wall
    depth = packing.radius[None, :, None] - np.einsum(
        "tpwa,wa->tpw", run.position[:, :, None, :] - point[None, None], normal)
    walls = (depth > 0.0).sum(axis=(1, 2)) / n
    touching = pairs + walls
    print(f"{CONFIG.name}: {n} beads, {len(lists.pair_i) / n:.2f} candidate pairs and "
          f"{len(lists.wall_of) / n:.2f} wall contacts per bead in the lists; touching per "
          f"bead over {len(touching)} states: pairs {pairs.mean():.2f}, walls "
          f"{walls.mean():.2f} (mean), both at most {touching.max():.2f}")
    law_ns = touching.mean() * scalar
    print(f"so the law is {law_ns:.1f} ns of a {args.evaluation:g} ns RK4 evaluation per "
          f"bead ({law_ns / args.evaluation:.0%}); the rest is the candidates' tests, the "
          "bookkeeping and the per-bead passes")


if __name__ == "__main__":
    main()
