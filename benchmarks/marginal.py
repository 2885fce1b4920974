"""Single-run marginal cost per bead-step: the paper's 1-2-1 channel with rotation, dt = 1e-7 s.

For RK4 and velocity Verlet it times ``simulate`` of configs/hex121.toml
(sampling every 10 steps, no saved states) for 0.2 ms and for 0.6 ms, best of
--repeat each, and prints (t(0.6 ms) - t(0.2 ms)) / 4000 steps / N: the cost
of one more step, without the set-up (packing, precompression, lists). It
times with this process's CPU time (``time.process_time``): on this shared
2-core machine wall-clock times of the same case varied by 2x, CPU times by a
few per cent. To compare two checkouts, run it alternately in each:

    python benchmarks/marginal.py                       # this checkout
    cd OTHER && PYTHONPATH=OTHER python /path/to/benchmarks/marginal.py

(issue 21's "single run, 1-2-1 + rotation, dt 1e-7, marginal cost per bead-step").
``--config`` times another config the same way, 2000 and 6000 steps of ``--dt``
(0: the config's own step), e.g. the 3D packing:

    python benchmarks/marginal.py --config configs/fcc-impact.toml --dt 0
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from granchan.model.config import load_config
from granchan.simulation import simulate

CONFIG = Path("configs") / "hex121.toml"


def marginal(integrator: str, repeat: int, config: Path = CONFIG,
             dt: float = 1e-7) -> tuple[float, int]:
    """(ns per bead-step of one more step, beads); dt 0: the config's own."""
    base = load_config(config).with_overrides({
        "solver.integrator": integrator, "solver.output_every": 100000,
        "solver.sensor_every": 10})
    if dt > 0.0:
        base = base.with_overrides({"solver.dt": dt})
    step = base.solver.dt
    short, long = (base.with_overrides({"solver.duration": k * step}) for k in (2000, 6000))
    beads = simulate(short).packing.size  # (also loads the kernels)
    t_short = min(_cpu(short) for _ in range(repeat))
    t_long = min(_cpu(long) for _ in range(repeat))
    return (t_long - t_short) / 4000 / beads * 1e9, beads


def _cpu(config) -> float:
    start = time.process_time()
    simulate(config)
    return time.process_time() - start


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--config", type=Path, default=CONFIG)
    parser.add_argument("--dt", type=float, default=1e-7, help="[s]; 0: the config's own")
    args = parser.parse_args(argv)
    for integrator in ("rk4", "verlet"):
        cost, beads = marginal(integrator, args.repeat, args.config, args.dt)
        print(f"{args.config.name} ({beads} beads), {integrator:6s} {cost:6.1f} ns per "
              "bead-step (marginal, CPU time)")


if __name__ == "__main__":
    main()
