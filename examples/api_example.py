"""The worked example of docs/api.md: simulate, save, reopen, measure (tests run it).

    python examples/api_example.py [OUTPUT_FOLDER]

A 64-bead chain struck at three speeds for 0.4 ms: the solitary wave's
speed grows with its force as V ~ F^(1/6) (Nesterenko), which the power-law
fit over the three runs recovers. Takes a few seconds after the first
compile.
"""

import sys
from pathlib import Path

import granchan


def main(folder: Path) -> dict:
    folder.mkdir(parents=True, exist_ok=True)
    config = granchan.load_config("configs/chain64-undamped.toml",
                                  {"solver.duration": 4e-4, "output.xdmf": False})
    print(f"{config.name}: {config.geometry.beads} beads, dt = {config.solver.dt:g} s")

    # one run, saved and read back: the same numbers
    run = granchan.simulate(config, {"striker.velocity": 1.0})
    path = run.save(folder / "chain-1ms.h5")
    again = granchan.open_run(path)
    table = granchan.wave_table(again)
    print(f"peak force at the first sensors: {table.peak_force[:3].round(1)} N")
    print(f"energy closure error: {run.closure_error:.1e} of E0")

    # three striker speeds; one power law V = C F^n over all their intervals
    speeds = (0.5, 1.0, 2.0)
    runs = granchan.simulate_many([config.with_overrides({"striker.velocity": v})
                                   for v in speeds])
    tables = [granchan.wave_table(r) for r in runs]
    law = granchan.pooled_fit(tables, skip_first=2)
    print(f"V = {law.coefficient:.4g} F^{law.exponent:.4f} "
          f"(Nesterenko: n = 1/6 = 0.1667), {law.n_points} intervals")
    return {"exponent": law.exponent, "peak_force": table.peak_force,
            "closure_error": run.closure_error, "path": path}


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("runs/api-example"))
