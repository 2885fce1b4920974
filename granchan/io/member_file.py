"""A batch member's run file, its rows kept on disk as the batch runs (a sweep's points).

:class:`MemberFile` is the sink that an ensemble batch
(:class:`granchan.ensemble_batch.Batch` with ``sinks``) hands each member's rows
to. The rows are appended, as raw float64 rows, to two hidden files beside the
run file (:func:`member_partials`: ``.NAME.h5.samples.tmp``, a sensor sample's
forces and energy terms a row, and ``.NAME.h5.states.tmp``, a saved state's
positions, velocities, angles and spins a row), so a batch holds one buffer of
rows in memory, not the run, and its checkpoint holds no rows: only how many each
member's files have. :meth:`MemberFile.resume` keeps that many (the rows after the
checkpoint are written again). :meth:`MemberFile.finish` writes the run file with
:func:`granchan.io.runfile.write_run` from the rows mapped back from disk
(``np.memmap``), so it is byte for byte the file of the run held in memory,
however the batch's chunks (or a Ctrl-C and resume) split the appends. A member
that ran alone (``simulate``: a 3D run, one recording contacts) hands over its
whole Run (:meth:`MemberFile.take`), which is written as it is.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from granchan.io.runfile import write_run
from granchan.kernels.dem import N_ENERGY


def member_partials(path: str | Path) -> tuple[Path, Path]:
    """The hidden files that hold the samples and the states of the run file ``path``
    while its batch runs."""
    path = Path(path)
    return (path.parent / f".{path.name}.samples.tmp",
            path.parent / f".{path.name}.states.tmp")


def remove_partials(path: str | Path) -> None:
    """Remove the row files of the run file ``path`` (its run finished or started again)."""
    for partial in member_partials(path):
        partial.unlink(missing_ok=True)


class MemberFile:
    """One member's rows on disk, then its run file at ``path`` for ``config``."""

    def __init__(self, path: str | Path, config):
        self.path, self.config = Path(path), config
        self.partials = member_partials(self.path)
        self.files = None  # (samples, states), open for appending
        self.widths = (0, 0)  # floats a sample row and a state row hold
        self.whole = None  # a member that ran alone: its Run (take)

    def start(self, packing) -> None:
        """Empty row files for a run of ``packing``."""
        self._open(packing, "wb")

    def resume(self, packing, states: int, samples: int) -> None:
        """Keep the first ``states`` state rows and ``samples`` sample rows of the files (a
        batch checkpoint's counts). OSError or ValueError where a file is missing or
        shorter: the batch then starts again (:meth:`start`)."""
        self._open(packing, "r+b")
        for handle, rows, width in zip(self.files, (samples, states), self.widths):
            size = rows * width * 8
            if handle.seek(0, 2) < size:
                self.close()
                raise ValueError(f"{handle.name}: fewer rows than its batch's checkpoint")
            handle.truncate(size)
            handle.seek(size)

    def _open(self, packing, mode: str) -> None:
        self.close()
        self.whole = None
        self.n, self.n_sensors = packing.size, len(packing.sensors)
        self.widths = (self.n_sensors + N_ENERGY, 6 * self.n)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.files = tuple(open(p, mode) for p in self.partials)  # noqa: SIM115 (kept open)

    def append_samples(self, sensor_force: np.ndarray, energy: np.ndarray) -> None:
        """Sensor samples (k, S) [N] and their energy rows (k, N_ENERGY) [J]."""
        rows = np.empty((len(sensor_force), self.widths[0]))
        rows[:, :self.n_sensors] = sensor_force
        rows[:, self.n_sensors:] = energy
        self.files[0].write(rows.tobytes())

    def append_states(self, rows: dict[str, np.ndarray]) -> None:
        """Saved states: position, velocity (k, N, 2), angle, omega (k, N)."""
        k = len(rows["angle"])
        block = np.concatenate([rows["position"].reshape(k, -1), rows["velocity"].reshape(k, -1),
                                rows["angle"], rows["omega"]], axis=1)
        self.files[1].write(block.tobytes())

    def take(self, run) -> None:
        """A member that ran alone (``simulate``: a 3D run, one recording contacts, a group
        of one): its whole Run, held as it is and written by :meth:`finish`."""
        self.close()
        self.whole = run

    def flush(self) -> None:
        """Flush the rows so far to the files (before a checkpoint counts them)."""
        for handle in self.files or ():
            handle.flush()

    def _mapped(self, which: int) -> np.ndarray:
        """The rows of a file as (rows, width), mapped from disk (not read into memory)."""
        self.flush()
        width = self.widths[which]
        rows = self.files[which].seek(0, 2) // (8 * width)
        if rows == 0:
            return np.zeros((0, width))
        return np.memmap(self.partials[which], np.float64, "r", shape=(rows, width))

    def energy(self) -> np.ndarray:
        """The energy rows so far, (samples, N_ENERGY), mapped from disk."""
        return self._mapped(0)[:, self.n_sensors:]

    def rows(self, run):
        """``run`` (a batch member's Run, which holds only its energy) with its sensor
        forces and states mapped from the files (a member that ran alone: its Run)."""
        if self.whole is not None:
            return self.whole
        samples, states = self._mapped(0), self._mapped(1)
        n, k = self.n, len(states)
        return dataclasses.replace(
            run, sensor_force=samples[:len(run.sensor_time), :self.n_sensors],
            position=states[:, :2 * n].reshape(k, n, 2),
            velocity=states[:, 2 * n:4 * n].reshape(k, n, 2),
            angle=states[:, 4 * n:5 * n], omega=states[:, 5 * n:])

    def finish(self, run) -> Path:
        """Write the run file (:func:`write_run`, atomically, with its sidecar) of ``run``
        with the rows of the files, remove the files; returns the path."""
        write_run(self.path, self.config, self.rows(run))
        self.discard()
        return self.path

    def discard(self) -> None:
        """Close and remove the row files (the run file, if any, stays)."""
        self.close()
        remove_partials(self.path)

    def close(self) -> None:
        """Close the files (they stay, for a resume)."""
        for handle in self.files or ():
            handle.close()
        self.files = None
