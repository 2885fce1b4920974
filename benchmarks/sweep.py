"""Sweep throughput (runs per minute) of the paper's 1-2-1 set-up with 1 and 2 workers.

    python benchmarks/sweep.py [--points 24] [--workers 1,2] [--duration 2e-3] [--threads 1]

Each point is configs/hex121.toml (36 beads, RK4, dt = 5e-8 s, 2 ms: 40000
steps) at another striker speed, written to a fresh temporary folder; the
time includes starting the workers, loading the kernels and writing the run
files, as a user's sweep would. ``--threads T`` sets ``solver.threads``: each
worker's ensemble batches then run on T threads (granchan.simulate_many). On a
shared machine the numbers are noisy.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from granchan.batch.sweep import run_sweep

CONFIG = Path(__file__).resolve().parents[1] / "configs" / "hex121.toml"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=24)
    parser.add_argument("--workers", default="1,2")
    parser.add_argument("--duration", type=float, default=2e-3, help="[s] simulated per point")
    parser.add_argument("--threads", type=int, default=1, help="solver.threads of every point")
    args = parser.parse_args(argv)
    vary = [f"striker.velocity=0.5:1.5:{args.points}"]
    overrides = [f"solver.duration={args.duration}", f"solver.threads={args.threads}"]
    print(f"{CONFIG.name}: {args.points} points of {args.duration * 1e3:g} ms, "
          f"solver.threads = {args.threads}")
    print(f"{'workers':>7} {'seconds':>8} {'runs/min':>9}")
    for workers in (int(w) for w in args.workers.split(",")):
        with tempfile.TemporaryDirectory(prefix="granchan-sweep-") as folder:
            start = time.perf_counter()
            result = run_sweep(CONFIG, vary, overrides=overrides, output_dir=folder,
                               workers=workers)
            seconds = time.perf_counter() - start
        done = result.count("complete")
        print(f"{workers:>7} {seconds:>8.2f} {done / seconds * 60:>9.1f}", flush=True)


if __name__ == "__main__":
    main()
