"""Which source files a run's numbers depend on: the cache key's code digest.

A run is determined by its resolved config and by the code that turns the
config into numbers: the model (config, packing, contact coefficients), the
kernels, the time loop and the run-file writer. Those are named here as
folders and files relative to the package, so a module added to ``model/`` or
``kernels/`` is covered without anyone updating a list, and a module that only
reads runs (analysis, figures, report, fitting, batch) never invalidates a
cached run.

This module uses the standard library only: the Makefile runs it as a script
(``python3 granchan/batch/code_files.py``) to get the same list for its
prerequisites, before granchan is installed.
"""

from __future__ import annotations

import sys
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent.parent
# folders (every *.py below them) and single files, relative to the package
SIMULATION_CODE = ("model", "kernels", "simulation.py", "ensemble.py", "ensemble_batch.py",
                   "loop.py", "recorder.py", "run.py", "io/runfile.py", "io/stream.py", "io/contacts.py", "io/atomic.py",
                   "errors.py")


def simulation_code(package: Path = PACKAGE) -> list[Path]:
    """The source files of :data:`SIMULATION_CODE`, sorted, as absolute paths."""
    files: list[Path] = []
    for entry in SIMULATION_CODE:
        path = package / entry
        files.extend(sorted(path.rglob("*.py")) if path.is_dir() else [path])
    return sorted(files)


if __name__ == "__main__":  # the Makefile's SIM_CODE: paths relative to the repository
    root = PACKAGE.parent
    print(" ".join(f.relative_to(root).as_posix() for f in simulation_code()))
    sys.exit(0)
