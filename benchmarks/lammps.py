"""granchan vs LAMMPS: cost per bead per step, and the 10^5-bead check on 2 MPI ranks.

    python benchmarks/lammps.py [--sizes 1e4,1e5,1e6] [--skip-costs] [--agreement]
                                [--check] [--check-beads 1e5] [--dt 5e-8] [--set KEY=VALUE]

Cost: a ``hex-packing`` of about N beads (rows = 100 when N >= 1e5, else
square), the paper's full model, struck at 0.55 m/s, dt = 5e-8 s,
sensor_every = 10, only the initial state saved (a 10^6-bead state dump
would dominate a short run). granchan: RK4 and Verlet (one thread), best of two
runs of S steps after a one-step set-up, (t_S - t_1)/((S - 1) N). LAMMPS
(the exported deck, ``granchan lammps``): its own "Loop time" of S steps
(setup excluded, the sensor dumps included) / (S N), on 1 and 2 MPI ranks.
``--dt`` and ``--set`` (repeatable) change the cost runs' set-up, e.g. the
kernel issue's (Hertz + Mindlin + walls, no damping, dt = 1e-7 s):
``--dt 1e-7 --set contact.axial_damping=0 --set contact.rotational_damping=0``.

``--lattice fcc``: the same on a 3D FCC crystal (``geometry.dimension = 3``,
c x c x c conventional cells, 4 c^3 beads about N; issue 24's 1e5-bead check).

--check: the issue's "Done when" for large packings: a hex packing of
--check-beads beads (rows = 100) run long enough for the wave to pass the
fifth sensor, by LAMMPS on 2 ranks and by granchan's Verlet (1 thread) at
the same dt; prints the first five sensors' peaks and their relative
differences (target: within 1%).

Timings are those of whatever machine runs this (shared machines are noisy):
compare within one run.
"""

from __future__ import annotations

import argparse
import math
import tempfile
import time
from pathlib import Path

import numpy as np

from granchan.analysis import find_peaks
from granchan.io.lammps import lammps_experiment, read_lammps_output
from granchan.model.config import load_config
from granchan.simulation import simulate

STEPS = {1e4: 200, 1e5: 40, 1e6: 20}
# the FCC crystal's: 100 steps at 1e5 beads, so that the one-step set-up subtracted
# (tens of ms, which vary) is a small part of the loop's time
STEPS_3D = {1e4: 200, 1e5: 100, 1e6: 20}
NO_STATES = 1000  # output_every = NO_STATES x steps: only the initial state is saved


def packing_text(n: float, dt: float, integrator: str = "verlet", threads: int = 1,
                 lattice: str = "hex") -> str:
    solver = (f'[solver]\ndt = {dt!r}\nintegrator = "{integrator}"\nthreads = {threads}\n'
              "sensor_every = 10\n")
    if lattice == "fcc":  # 3D: c x c x c conventional cells of 4 beads, 4 c^3 ~ n
        cells = max(1, round((n / 4) ** (1 / 3)))
        return (f'[geometry]\nkind = "fcc"\ndimension = 3\ncells = [{cells}, {cells}, '
                f'{cells}]\n' + solver)
    rows = 100 if n >= 1e5 else math.ceil(math.sqrt(n))
    columns = math.ceil((n + rows / 2) / rows)
    return (f'[geometry]\nkind = "hex-packing"\nrows = {rows}\ncolumns = {columns}\n'
            f'[solver]\ndt = {dt!r}\nintegrator = "{integrator}"\nthreads = {threads}\n'
            "sensor_every = 10\n")


def granchan_cost(n: float, integrator: str, threads: int, steps: int, dt: float = 5e-8,
                  extra: tuple = (), lattice: str = "hex") -> float:
    """[ns] per bead per step (extra: KEY=VALUE overrides)."""
    text = packing_text(n, dt, integrator, threads, lattice)
    config = load_config(text=text, overrides=[*extra, f"solver.duration={steps * dt!r}",
                                               f"solver.output_every={NO_STATES * steps}"])
    one = config.with_overrides({"solver.duration": dt, "solver.output_every": 1})
    simulate(one)  # compiles/loads the kernels, builds nothing we keep
    start = time.perf_counter()
    result = simulate(one)
    setup = time.perf_counter() - start
    best = math.inf
    for _ in range(2):
        start = time.perf_counter()
        result = simulate(config)
        best = min(best, time.perf_counter() - start)
    return (best - setup) / ((steps - 1) * result.packing.size) * 1e9


def lammps_cost(n: float, ranks: int, steps: int, folder: Path, dt: float = 5e-8,
                extra: tuple = (), lattice: str = "hex") -> float:
    """[ns] per bead per step (LAMMPS's loop time)."""
    config = load_config(text=packing_text(n, dt, lattice=lattice),
                         overrides=[*extra, f"solver.duration={steps * dt!r}",
                                    f"solver.output_every={NO_STATES * steps}"])
    deck, _, loop_time = lammps_experiment(config, folder, run=True, ranks=ranks)
    return loop_time / (steps * deck.packing.size) * 1e9


def check(beads: float, folder: Path) -> None:
    dt, duration = 1e-7, 6e-4
    text = packing_text(beads, dt)
    config = load_config(text=text, overrides={"solver.duration": duration,
                                               "solver.output_every": 6000})
    start = time.perf_counter()
    _, path, loop = lammps_experiment(config, folder, run=True, ranks=2)
    lammps = read_lammps_output(config, folder)
    wall = time.perf_counter() - start
    start = time.perf_counter()
    granchan = simulate(config)
    own = time.perf_counter() - start
    peak_l, time_l = find_peaks(lammps.sensor_time, lammps.sensor_force[:, :5])
    peak_g, time_g = find_peaks(granchan.sensor_time, granchan.sensor_force[:, :5])
    print(f"\n{granchan.packing.size} beads, dt = {dt:g} s, {duration * 1e3:g} ms: LAMMPS on 2 "
          f"ranks {loop:.1f} s loop ({wall:.1f} s with I/O), granchan Verlet 1 thread "
          f"{own:.1f} s; run file {path}")
    print("sensor  granchan peak [N]  LAMMPS peak [N]  rel. diff   dt_peak [us]")
    for k in range(5):
        print(f"{k + 1:6d}  {peak_g[k]:17.4f}  {peak_l[k]:15.4f}  {peak_l[k] / peak_g[k] - 1:+9.2e}"
              f"  {(time_l[k] - time_g[k]) * 1e6:+10.3f}")
    worst = np.max(np.abs(peak_l / peak_g - 1.0))
    print(f"largest relative difference {worst:.2e} (target < 1e-2): "
          f"{'met' if worst < 1e-2 else 'NOT met'}")


AGREEMENT = [  # the "Done when" set-ups (tests/test_lammps.py runs the same)
    ("chain64-undamped", []), ("hex121-axial", []), ("hex121-rotational", []),
    ("hex121-rotational", ['contact.wall_tangential_stiffness="mindlin"']),
    ("chain64", []), ("hex121-axial-damping", []), ("hex121-rotational-damping", []),
]


def agreement(folder: Path) -> None:
    """Largest sensor-peak and peak-time differences, LAMMPS vs granchan's Verlet."""
    print("| config | largest rel. peak difference | largest peak-time difference [us] |")
    print("| --- | --- | --- |")
    for name, overrides in AGREEMENT:
        config = load_config(f"configs/{name}.toml", [*overrides, 'solver.integrator="verlet"',
                                                      "solver.sensor_every=10"])
        lammps_experiment(config, folder / name, run=True)
        lammps = read_lammps_output(config, folder / name)
        granchan = simulate(config)
        peak_l, time_l = find_peaks(lammps.sensor_time, lammps.sensor_force)
        peak_g, time_g = find_peaks(granchan.sensor_time, granchan.sensor_force)
        label = name + (" (wall stiffness mindlin)" if overrides else "")
        print(f"| {label} | {np.max(np.abs(peak_l / peak_g - 1)):.1e} | "
              f"{np.max(np.abs(time_l - time_g)) * 1e6:.1e} |", flush=True)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="1e4,1e5,1e6")
    parser.add_argument("--check", action="store_true")
    parser.add_argument("--check-beads", type=float, default=1e5)
    parser.add_argument("--skip-costs", action="store_true")
    parser.add_argument("--agreement", action="store_true",
                        help="also the paper set-ups' LAMMPS vs granchan differences")
    parser.add_argument("--dt", type=float, default=5e-8, help="[s] time step of the cost runs")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="config override of the cost runs (repeatable)")
    parser.add_argument("--lattice", choices=("hex", "fcc"), default="hex",
                        help="the cost runs' packing: 2D hex packing, or a 3D FCC crystal "
                        "(geometry.dimension = 3, about N beads in c x c x c cells)")
    args = parser.parse_args()
    cost = dict(dt=args.dt, extra=tuple(args.set), lattice=args.lattice)
    with tempfile.TemporaryDirectory(prefix="granchan-lammps-") as tmp:
        tmp = Path(tmp)
        if not args.skip_costs:
            print(f"ns per bead per step ({args.lattice} packings, dt = {args.dt:g} s, "
                  "sensor_every = 10"
                  + "".join(f", {o}" for o in args.set) + ")")
            print("beads     steps      RK4   Verlet  LAMMPS 1r  LAMMPS 2r")
            for size in (float(s) for s in args.sizes.split(",")):
                steps = (STEPS_3D if args.lattice == "fcc" else STEPS).get(size, 20)
                row = [granchan_cost(size, "rk4", 1, steps, **cost),
                       granchan_cost(size, "verlet", 1, steps, **cost),
                       lammps_cost(size, 1, steps, tmp / f"{size:g}-1", **cost),
                       lammps_cost(size, 2, steps, tmp / f"{size:g}-2", **cost)]
                print(f"{size:<9.0e} {steps:5d}  " + "  ".join(f"{v:7.0f}" for v in row),
                      flush=True)
        if args.agreement:
            agreement(tmp)
        if args.check:
            check(args.check_beads, tmp / "check")


if __name__ == "__main__":
    main()
