"""The Python API a notebook relies on: load, simulate, open, save, analyse.

Re-exported at the top level (``granchan.simulate(...)`` and so on), so a
notebook reads::

    import granchan
    run = granchan.simulate("configs/chain64.toml", {"solver.duration": 2e-4})
    run.save("chain.h5")
    table = granchan.wave_table(granchan.open_run("chain.h5"))

Every function here is a thin door onto the module that owns the work
(:mod:`granchan.model.config`, :mod:`granchan.simulation`,
:mod:`granchan.io.runfile`); those are imported on first call, so that
``import granchan`` stays cheap (no Numba, no HDF5). docs/api.md has the
worked example.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Iterable, Mapping

Overrides = Mapping[str, Any] | Iterable[str] | None


def load_config(path: str | Path, overrides: Overrides = None):
    """A validated :class:`granchan.model.config.Config` from a TOML file.

    overrides: ``{"striker.velocity": 1.0, "solver.duration": 2e-4}`` (dotted
    keys, Python values) or ``["striker.velocity=1.0"]`` (as ``--set`` takes).
    Raises :class:`granchan.errors.ConfigError` (one line) on any mistake; a bad
    override is named by its key: ``striker.velocity: expected a number, got "fast"``.
    """
    from granchan.model.config import load_config as _load, python_overrides

    return _load(path, python_overrides(overrides))


def simulate(config, overrides: Overrides = None, *, progress=None):
    """Simulate a config (a path or a loaded Config) and return its :class:`Run`.

    Never raises for an unstable run: check ``run.complete`` and
    ``run.message``. ``progress(step, total_steps)`` is called after each chunk.
    """
    from granchan.model.config import as_config
    from granchan.simulation import simulate as _simulate

    return _simulate(as_config(config, overrides), progress=progress)


def open_run(path: str | Path, *, states: bool = True):
    """Read a run file (``granchan run`` or ``Run.save``); InputError if it is not one."""
    from granchan.io.runfile import read_run

    return read_run(path, states=states)


def simulate_many(configs, overrides: Overrides = None, *, threads: int = 1,
                  progress=None, checkpoint_dir: str | Path | None = None,
                  outputs=None) -> list:
    """Simulate several configs (paths or Configs), in order; a list of runs.

    Configs that share a packing topology advance together in the ensemble
    kernel (:func:`granchan.ensemble.simulate_many`), each result bit for bit
    what :func:`simulate` gives for that config; the others run alone, and a
    warning on the ``granchan.ensemble`` logger says how many and why.

    progress(members done, members): after each chunk of the kernel (about 4 times a
    second), a running batch's members counted by the share of their steps taken.
    checkpoint_dir: a folder for the batches' checkpoints (every
    ``solver.checkpoint_every`` of the first config, and on Ctrl-C or SIGTERM, which
    then raise :class:`~granchan.errors.Interrupted` at the next chunk boundary); the
    same call again continues each batch from its checkpoint, bit for bit.
    outputs: a run-file path per config. Each batch's rows then go to disk as it runs
    (a buffer of at most 64 MiB in memory, :class:`granchan.io.member_file.MemberFile`)
    and each run file is written at the end, byte for byte the file ``run.save(path)``
    writes; the runs returned are read back from them without their states (open them
    with :func:`open_run` for those). With ``checkpoint_dir``, an interrupted call's
    rows stay beside the run files for the next call to continue.
    """
    from granchan.ensemble import simulate_many as _many
    from granchan.model.config import as_config

    configs = [as_config(config, overrides) for config in configs]
    sinks = None
    if outputs is not None:
        from granchan.io.member_file import MemberFile

        outputs = list(outputs)
        if len(outputs) != len(configs):
            raise ValueError(f"simulate_many: {len(outputs)} outputs for {len(configs)} "
                             "configs (one run-file path per config)")
        sinks = [MemberFile(path, config) for path, config in zip(outputs, configs)]
    try:
        if checkpoint_dir is None:
            runs = _many(configs, threads=threads, progress=progress, sinks=sinks)
        else:
            runs = _checkpointed(configs, threads, progress, checkpoint_dir, sinks)
    except BaseException:
        for sink in sinks or ():
            sink.close()
        raise
    if sinks is None:
        return runs
    from granchan.io.runfile import read_run

    return [read_run(sink.finish(run), states=False) for sink, run in zip(sinks, runs)]


def _checkpointed(configs, threads, progress, checkpoint_dir, sinks) -> list:
    """simulate_many with batch checkpoints in ``checkpoint_dir``, stopped by Ctrl-C or
    SIGTERM at a chunk boundary."""
    from granchan.ensemble import simulate_many as _many
    from granchan.io.checkpoint import BatchCheckpoints, checkpoint_interval
    from granchan.loop import interrupt_flag

    Path(checkpoint_dir).mkdir(parents=True, exist_ok=True)
    store = BatchCheckpoints(checkpoint_dir, checkpoint_interval(configs[0]) if configs else 0)
    with interrupt_flag() as interrupted:
        return _many(configs, threads=threads, progress=progress, store=store,
                     stop=lambda: interrupted() != 0, sinks=sinks)
