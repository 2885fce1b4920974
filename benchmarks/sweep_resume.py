"""A batched sweep stopped by Ctrl-C part way, then run again: what the rerun costs.

    python benchmarks/sweep_resume.py [--at 0.6] [--duration 0.05] [--workers 1]

The sweep is issue 22's: configs/hex121.toml, ``--vary
striker.velocity=0.5:5:4 --vary contact.friction=0.05,0.2 --set
solver.duration=0.05``, 8 points that share a packing and so run as one
ensemble batch. Three real ``granchan sweep`` processes, each in a folder of
its own and its own process group (as a terminal's Ctrl-C reaches it):

1. the full sweep, timed (``full``);
2. the same sweep sent SIGINT ``--at`` x full after its start (a batch
   checkpoint is saved at the next chunk boundary, exit 130);
3. the same command again in that folder, timed (``rerun``), which continues
   the batch from its checkpoint.

Printed: both wall times, their ratio (the issue's target: at most 0.6 for a
Ctrl-C at 60%), and whether every run file of the rerun is byte for byte the
full sweep's (``SOURCE_DATE_EPOCH=0`` pins the files' timestamps). Times
include process start-up, planning and writing the run files, as a user sees
them; the kernels are compiled first (an untimed warm-up sweep). On a shared
machine the numbers are noisy.
"""

from __future__ import annotations

import argparse
import filecmp
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "configs" / "hex121.toml"


def sweep(folder: Path, duration: float, workers: int) -> list[str]:
    return [sys.executable, "-m", "granchan", "sweep", str(CONFIG),
            "--vary", "striker.velocity=0.5:5:4", "--vary", "contact.friction=0.05,0.2",
            "--set", f"solver.duration={duration}", "--workers", str(workers), "-q",
            "-o", str(folder)]


def timed(command: list[str], env: dict, stop_after: float | None = None) -> tuple[float, int]:
    """(wall seconds, exit code) of ``command``; SIGINT to its group after ``stop_after``."""
    start = time.perf_counter()
    child = subprocess.Popen(command, env=env, start_new_session=True,
                             stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    if stop_after is not None:
        try:
            child.wait(stop_after)
        except subprocess.TimeoutExpired:
            os.killpg(child.pid, signal.SIGINT)
    _, err = child.communicate()
    if child.returncode not in (0, 130):
        sys.exit(f"{' '.join(command)}: exit {child.returncode}\n{err.decode()}")
    return time.perf_counter() - start, child.returncode


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--at", type=float, default=0.6, help="Ctrl-C at this share of the "
                        "full sweep's time")
    parser.add_argument("--duration", type=float, default=0.05, help="[s] simulated per point")
    parser.add_argument("--workers", type=int, default=1)
    args = parser.parse_args(argv)
    env = dict(os.environ, SOURCE_DATE_EPOCH="0")
    with tempfile.TemporaryDirectory(prefix="granchan-resume-") as top:
        top = Path(top)
        timed(sweep(top / "warm", 1e-4, args.workers), env)  # compile (untimed)
        full, _ = timed(sweep(top / "full", args.duration, args.workers), env)
        stopped, code = timed(sweep(top / "cut", args.duration, args.workers), env,
                              stop_after=args.at * full)
        held = sorted(p.name for p in (top / "cut").glob(".batch-*.checkpoint"))
        held_mb = sum(p.stat().st_size for p in (top / "cut").glob(".batch-*.checkpoint")) / 1e6
        rerun, _ = timed(sweep(top / "cut", args.duration, args.workers), env)
        files = sorted(p.name for p in (top / "full").glob("*.h5"))
        same = all(filecmp.cmp(top / "full" / f, top / "cut" / f, shallow=False) for f in files)
    print(f"{CONFIG.name}: 8 points of {args.duration * 1e3:g} ms in one batch, "
          f"--workers {args.workers}")
    print(f"full sweep            {full:7.1f} s")
    print(f"Ctrl-C at {args.at:.0%}          {stopped:7.1f} s (exit {code}; "
          f"{len(held)} batch checkpoint{'s' if len(held) != 1 else ''} kept, "
          f"{held_mb:.2f} MB)")
    print(f"rerun                 {rerun:7.1f} s = {rerun / full:.2f} of the full sweep")
    print(f"run files identical   {'yes' if same else 'NO'} ({len(files)} files)")


if __name__ == "__main__":
    main()
