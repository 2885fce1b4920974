"""A batch member's run file, written as the batch runs (a sweep's streamed points).

:class:`MemberFile` is the sink that an ensemble batch
(:class:`granchan.ensemble_batch.Batch` with ``sinks``) hands each member's rows
to, chunk by chunk. The rows grow in the hidden partial file beside the run file
(``.NAME.h5.partial.tmp``, as ``granchan run`` streams one run), so a batch holds
one chunk of rows in memory, not the run, and its checkpoint holds no rows: only
how many each member's file has. :meth:`MemberFile.resume` keeps that many (the
rows after the checkpoint are written again) and :meth:`MemberFile.finish` writes
the attributes and renames the file into place, with its XDMF sidecar, as
:func:`granchan.io.runfile.write_run` writes a run held in memory: the same
writer (:class:`granchan.io.stream.RunStream`), so the files hold the same data.
"""

from __future__ import annotations

import os
from pathlib import Path

import h5py
import numpy as np

from granchan.io.checkpoint import partial_path
from granchan.io.runfile import root_attributes, write_sidecar
from granchan.io.stream import RunStream, output_choices
from granchan.kernels.dem import ENERGY_TERMS


class MemberFile:
    """One member's run file at ``path`` for ``config``, growing in its partial file."""

    def __init__(self, path: str | Path, config):
        self.path, self.config = Path(path), config
        self.partial = partial_path(self.path)
        self.fields, self.compression = output_choices(config)
        self.file: h5py.File | None = None
        self.stream: RunStream | None = None

    def _constants(self):
        solver = self.config.solver
        return solver.dt, solver.output_every, solver.sensor_every

    def start(self, packing) -> None:
        """A new partial file with ``packing``'s static datasets and no rows."""
        self.close()
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.file = h5py.File(self.partial, "w", track_order=True)
        self.stream = RunStream.create(self.file, packing, *self._constants(), self.fields,
                                       self.compression)

    def resume(self, states: int, samples: int) -> None:
        """Reopen the partial file, keeping its first ``states`` and ``samples`` rows
        (a batch checkpoint's counts). OSError or ValueError where it is missing,
        unreadable or shorter: the batch then starts again (:meth:`start`)."""
        self.close()
        self.file = h5py.File(self.partial, "r+")
        stream = RunStream(self.file, *self._constants(), self.fields)
        if stream.states < states or stream.samples < samples:
            self.close()
            raise ValueError(f"{self.partial}: fewer rows than its batch's checkpoint")
        stream.truncate(states, samples)
        self.stream = stream

    def append_samples(self, sensor_force: np.ndarray, energy) -> None:
        self.stream.append_samples(sensor_force, energy)

    def append_states(self, rows: dict[str, np.ndarray]) -> None:
        self.stream.append_states({name: rows[name] for name in self.fields})

    def take(self, run) -> None:
        """A new partial file holding the whole of ``run`` (a member that ran alone)."""
        self.start(run.packing)
        self.append_states({name: getattr(run, name) for name in self.fields})
        self.append_samples(run.sensor_force, {t: run.energy[t] for t in ENERGY_TERMS})

    def energy(self) -> np.ndarray:
        """The energy rows written so far, (samples, len(ENERGY_TERMS))."""
        energy = self.stream.energy()
        return np.column_stack([energy[t] for t in ENERGY_TERMS])

    def finish(self, run) -> Path:
        """Write ``run``'s attributes (it holds the energy rows, as the batch's results
        do) and rename the file into place; returns the path."""
        self.stream.finish(root_attributes(run, self.config), run.initial_energy,
                           run.closure_error, run.contacts)
        self.close()
        os.replace(self.partial, self.path)
        write_sidecar(self.path, self.config)
        return self.path

    def flush(self) -> None:
        """Flush the rows so far to disk (before a checkpoint counts them)."""
        if self.file is not None:
            self.file.flush()

    def close(self) -> None:
        """Close the partial file (it stays, for a resume)."""
        if self.file is not None:
            self.file.close()
        self.file = self.stream = None
