"""Cost per particle-step and memory per bead vs N, for RK4 and Verlet (a single run is serial).

    python benchmarks/scale.py [--sizes 1e3,1e4,1e5,1e6]

Each case is a square ``hex-packing`` (rows = columns = ceil(sqrt(N))),
struck at the paper's 0.55 m/s, dt = 5e-8 s, run in a fresh process so
that its peak memory is its own: the process loads the kernels (a tiny
warm-up run), notes its peak RSS, builds the packing, runs one step (the
set-up: contact lists and coefficients) and then S steps, three times; the
cost per particle-step is (min t_S - t_1) / ((S - 1) N). ``sensor_every`` = 10 and
``output_every`` = S, so outputs stay small. Memory per bead is (peak RSS
of the run - peak RSS before the packing was built) / N: the packing, the
contact lists, the integrator's work vectors and two saved frames.

Timings come from whatever machine runs this; on a shared machine they are
noisy (the best of three is kept): compare within one run.
"""

from __future__ import annotations

import argparse
import json
import math
import resource
import subprocess
import sys
import time

STEPS = {1e3: 2000, 1e4: 400, 1e5: 100, 1e6: 20}
REPEATS = 3


def case(n: int, integrator: str, threads: int, steps: int) -> dict:
    """Run one case in this process; returns its measurements."""
    from granchan.model.config import load_config
    from granchan.model.geometry import build_packing
    from granchan.simulation import simulate

    side = math.ceil(math.sqrt(n))
    text = (f'[geometry]\nkind = "hex-packing"\nrows = {side}\ncolumns = {side}\n'
            f'[solver]\ndt = 5e-8\nintegrator = "{integrator}"\nthreads = {threads}\n'
            f"sensor_every = 10\noutput_every = {steps}\n")
    tiny = load_config(text=text.replace(f"rows = {side}\ncolumns = {side}",
                                         "rows = 3\ncolumns = 4"),
                       overrides={"solver.duration": 2e-7, "solver.output_every": 1})
    simulate(tiny)  # loads the kernels from Numba's cache
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    config = load_config(text=text, overrides={"solver.duration": steps * 5e-8})
    packing = build_packing(config)
    start = time.perf_counter()
    simulate(config.with_overrides({"solver.duration": 5e-8, "solver.output_every": 1}),
             packing=packing)
    setup = time.perf_counter() - start
    total = math.inf
    result = None
    for _ in range(REPEATS):  # best of: the least disturbed by other processes
        del result  # (the last repeat's frames would count twice in the peak)
        start = time.perf_counter()
        result = simulate(config, packing=packing)
        total = min(total, time.perf_counter() - start)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    return {"n": packing.size, "integrator": integrator, "threads": result.extras["threads"],
            "steps": result.steps, "status": result.status,
            "ns_per_particle_step": (total - setup) / ((result.steps - 1) * packing.size) * 1e9,
            "setup_s": setup, "bytes_per_bead": (peak - before) / packing.size}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="1e3,1e4,1e5,1e6")
    parser.add_argument("--case", nargs=4, metavar=("N", "INTEGRATOR", "THREADS", "STEPS"),
                        help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.case:
        n, integrator, threads, steps = args.case
        print(json.dumps(case(int(float(n)), integrator, int(threads), int(steps))))
        return
    print("hex-packing, dt = 5e-8 s; one thread; one fresh process per case")
    print(f"{'N':>9} {'integrator':>10} {'threads':>7} {'steps':>6} {'ns/particle-step':>17} "
          f"{'set-up [s]':>10} {'bytes/bead':>10}")
    for size in (float(s) for s in args.sizes.split(",")):
        steps = STEPS.get(size, max(10, int(2e6 / size)))
        for integrator in ("rk4", "verlet"):
            for count in (1,):
                out = subprocess.run([sys.executable, __file__, "--case", str(size), integrator,
                                      str(count), str(steps)], capture_output=True, text=True)
                if out.returncode != 0:
                    print(f"{int(size):>9} {integrator:>10} {count:>7}  failed: "
                          f"{out.stderr.strip().splitlines()[-1:]}")
                    continue
                r = json.loads(out.stdout.strip().splitlines()[-1])
                print(f"{r['n']:>9} {r['integrator']:>10} {r['threads']:>7} {r['steps']:>6} "
                      f"{r['ns_per_particle_step']:>17.1f} {r['setup_s']:>10.2f} "
                      f"{r['bytes_per_bead']:>10.0f}", flush=True)


if __name__ == "__main__":
    main()
