"""The chunked time loop: kernels called chunk by chunk, rows handed to a sink.

:class:`TimeLoop` drives one run (built by ``granchan.simulation.prepare``)
with :func:`drive`, the chunk driver an ensemble batch runs on too:
each chunk calls the integrator (``rk4.integrate`` or ``verlet.integrate``
through the stepper) from the current step towards a chunk end, then hands
the sample and state rows it recorded to the sink, rebuilds the contact
lists if the kernel asked for it, and records contact lists (output.contacts).
The chunk length is set by wall time (:class:`Pace`: about
``CHUNK_SECONDS`` a chunk, whatever the packing's size), so progress,
checkpoints and Ctrl-C are served at least that often. The results do not
depend on where chunks end: the kernels carry everything between calls in
the state vector, the contact lists and the stepper (bit for bit; tested).

Sinks: :class:`MemorySink` holds the whole run (``simulate``);
``granchan.streamed.FileSink`` appends each chunk's rows to the run file
and keeps only one chunk in memory.

:meth:`TimeLoop.saved` / :meth:`TimeLoop.restore` are what a checkpoint
holds: every array the loop carries between chunks, by name.
"""

from __future__ import annotations

import signal
import threading
import time
from contextlib import contextmanager

import numpy as np

from granchan.errors import Terminated
from granchan.kernels import dem

CHUNK_SECONDS = 0.25  # wall time of one chunk: progress, checkpoints and Ctrl-C are this prompt


class Pace:
    """Chunk lengths [steps] that take about ``seconds`` of wall time each.

    Starts at one step and grows by at most 4x a chunk towards the measured
    step rate, so the first chunks (which may include compiling) stay short.
    """

    def __init__(self, seconds: float | None = None):
        self.seconds = CHUNK_SECONDS if seconds is None else seconds
        self.steps = 1

    def observe(self, steps: int, elapsed: float) -> None:
        if steps <= 0:
            return
        rate = steps / max(elapsed, 1e-9)
        self.steps = int(max(1, min(rate * self.seconds, 4 * max(self.steps, steps))))


def state_tails(dimension: int) -> dict[str, tuple[int, ...]]:
    """Each kernel output's shape per particle (3D: the angle rows hold quaternions)."""
    if dimension == 3:
        return {"position": (3,), "velocity": (3,), "angle": (4,), "omega": (3,)}
    return {"position": (2,), "velocity": (2,), "angle": (), "omega": ()}


def outputs_for(n_samples: int, n_states: int, n: int, n_sensors: int,
                initial_energy: np.ndarray, dimension: int = 2) -> dem.Outputs:
    """Zeroed :data:`dem.Outputs` for so many rows; in 3D the positions, velocities and
    spins are (T, N, 3) and the ``angle`` rows hold the orientations (T, N, 4)."""
    if dimension == 3:
        return dem.Outputs(np.zeros((n_samples, n_sensors)), np.zeros((n_samples, dem.N_ENERGY)),
                           np.zeros((n_states, n, 3)), np.zeros((n_states, n, 3)),
                           np.zeros((n_states, n, 4)), np.zeros((n_states, n, 3)),
                           initial_energy)
    return dem.Outputs(np.zeros((n_samples, n_sensors)), np.zeros((n_samples, dem.N_ENERGY)),
                       np.zeros((n_states, n, 2)), np.zeros((n_states, n, 2)),
                       np.zeros((n_states, n)), np.zeros((n_states, n)), initial_energy)


def drive(runner, chunk, stop=None, on_chunk=None, pace: Pace | None = None) -> bool:
    """The chunk driver of every run: a :class:`TimeLoop` and an ensemble batch
    (granchan.ensemble_batch.Batch) alike. Calls ``chunk(steps)`` (a kernel call of at
    most so many steps, which advances ``runner.step``) with chunk lengths from ``pace``
    until ``runner.finished`` (True) or ``stop()`` says so at a chunk boundary (False);
    on_chunk(runner) after each chunk, where the runner is consistent (progress,
    checkpoints). Ctrl-C and SIGTERM reach it through ``stop`` (:func:`interrupt_flag`).
    """
    pace = pace if pace is not None else Pace()
    while not runner.finished:
        if stop is not None and stop():
            return False
        began, start = time.perf_counter(), runner.step
        chunk(pace.steps)
        pace.observe(runner.step - start, time.perf_counter() - began)
        if on_chunk is not None:
            on_chunk(runner)
    return True


class MemorySink:
    """Outputs for the whole run, preallocated (what ``simulate`` returns)."""

    def __init__(self, n_samples: int, n_states: int, n: int, n_sensors: int,
                 initial_energy: np.ndarray, dimension: int = 2):
        self.outputs = outputs_for(n_samples, n_states, n, n_sensors, initial_energy,
                                   dimension)

    def limit(self, samples: int, states: int, step: int, step_end: int) -> int:
        return step_end

    def buffers(self, samples: int, states: int, sample_rows: int, state_rows: int):
        """(outputs, row of outputs' first sample, row of its first state)."""
        return self.outputs, 0, 0

    def commit(self, outputs, samples: tuple[int, int], states: tuple[int, int]) -> None:
        """Rows [a, b) of samples and states were recorded (already in place)."""


class TimeLoop:
    """One run's loop state between chunks and the chunk driver (module docstring).

    state: the flat state vector (granchan.kernels.dem); contacts: the
    simulate module's contact lists (``lists``, ``reference``, ``rebuild``,
    ``saved``, ``restore``); stepper: the integrator call; recorder: the
    contact recorder or None; run: a dict of the loop's constants (dt,
    total_steps, sensor_every, output_every, half_skin_sq, overlap_limit,
    ledger_tolerance, n).
    """

    def __init__(self, state, contacts, stepper, recorder, bodies, options, sensing, run):
        self.state, self.contacts, self.stepper, self.recorder = state, contacts, stepper, recorder
        self.bodies, self.options, self.sensing, self.run = bodies, options, sensing, run
        self.step, self.rebuilds, self.status, self.worst = 0, 0, dem.DONE, 0.0
        self.samples = self.states = 0  # sample and state rows recorded so far
        self.initial_energy = np.zeros(1)
        self.finished = False
        if recorder is not None:
            recorder.record(0, state, contacts)

    # ------------------------------------------------------------------ chunks
    def advance(self, sink, pace: Pace | None = None, stop=None, on_chunk=None) -> bool:
        """Run chunks until the run ends (True) or ``stop()`` says so at a boundary (False).

        on_chunk(loop) is called after each chunk (a list rebuild included: the
        loop is consistent at every chunk boundary, so a checkpoint may be taken there).
        """
        return drive(self, lambda steps: self.chunk(sink, steps), stop, on_chunk, pace)

    def chunk(self, sink, steps: int) -> bool:
        """One kernel call of at most ``steps`` steps; True when it ended in a list rebuild."""
        r = self.run
        se, oe, total = r["sensor_every"], r["output_every"], r["total_steps"]
        step_end = min(self.step + max(steps, 1), total)
        step_end = max(self.step + 1, sink.limit(self.samples, self.states, self.step, step_end))
        step_end = min(step_end, total)
        if self.recorder is not None:
            step_end = self.recorder.chunk_end(self.step, step_end)
        outputs, sample_row0, state_row0 = sink.buffers(
            self.samples, self.states, max(1, step_end // se - self.samples + 1),
            max(1, step_end // oe - self.states + 1))
        schedule = dem.Schedule(r["dt"], step_end, total, se, oe, r["half_skin_sq"],
                                r["overlap_limit"], r["ledger_tolerance"], sample_row0,
                                state_row0)
        status, reached, worst = self.stepper(self.state, self.step, self.contacts.lists,
                                              self.bodies, self.options, self.sensing,
                                              schedule, self.contacts.reference, outputs)
        self.worst = max(self.worst, worst)
        end = self._recorded_end(status, reached, total)
        samples, states = -(-end // se), -(-end // oe)
        sink.commit(outputs, (self.samples, samples), (self.states, states))
        self.samples, self.states, self.step, self.status = samples, states, reached, status
        if status == dem.REBUILD:
            self._rebuild()
        if self.recorder is not None and status in (dem.DONE, dem.REBUILD):
            self.recorder.record(self.step, self.state, self.contacts)
        self.finished = status not in (dem.DONE, dem.REBUILD) or (
            status == dem.DONE and self.step >= total)
        return status == dem.REBUILD

    def _recorded_end(self, status: int, reached: int, total: int) -> int:
        """One past the last step whose samples/state the kernel recorded in this chunk.

        RK4 records a step before taking it (the last step when the run ends);
        Verlet records each step after taking it. An unstable step is not kept.
        """
        if self.stepper.integrator == "verlet":
            return reached + 1 if status in (dem.DONE, dem.REBUILD) else reached
        return reached + 1 if status == dem.DONE and reached >= total else reached

    def _rebuild(self) -> None:
        n, contacts = self.run["n"], self.contacts
        dimension = self.run["dimension"]
        at = self._layout(len(contacts.pair_i), len(contacts.wall_of))
        ledger = self.state[at.ledger:at.total].copy()
        contacts.rebuild(self.state[at.position:at.velocity].reshape(n, dimension).copy(),
                         self.state[at.pair_slip:at.wall_slip],
                         self.state[at.wall_slip:at.pair_history],
                         self.state[at.pair_history:at.wall_history],
                         self.state[at.wall_history:at.ledger])
        self.state = np.concatenate([self.state[:at.pair_slip], contacts.pair_slip,
                                     contacts.wall_slip, contacts.pair_history,
                                     contacts.wall_history, ledger])
        self.rebuilds += 1

    # ------------------------------------------------------------ checkpoints
    def saved(self) -> tuple[dict[str, np.ndarray], dict]:
        """(arrays, counters): everything the loop carries between chunks."""
        arrays = {"state": self.state, "initial_energy": self.initial_energy,
                  **{f"contacts/{k}": v for k, v in self.contacts.saved().items()},
                  **{f"stepper/{k}": v for k, v in self.stepper.saved().items()}}
        if self.recorder is not None:
            arrays.update({f"recorder/{k}": v for k, v in self.recorder.saved().items()})
        counters = {"step": self.step, "rebuilds": self.rebuilds, "worst": self.worst,
                    "samples": self.samples, "states": self.states}
        return arrays, counters

    def fits(self, arrays: dict[str, np.ndarray]) -> bool:
        """Whether the state that :meth:`saved` returned has this loop's layout (a
        checkpoint written before a layout change, e.g. one with a Hertz run's contact
        histories, does not)."""
        at = self._layout(len(arrays["contacts/pair_i"]), len(arrays["contacts/wall_of"]))
        return np.shape(arrays["state"]) == (at.total,)

    def _layout(self, n_pairs: int, n_wall: int) -> dem.Layout:
        """The state's blocks for so many contacts (2D or 3D: run["dimension"])."""
        if self.run["dimension"] == 3:
            from granchan.kernels import dem3

            return dem3.layout3(self.run["n"], n_pairs, n_wall, self.contacts.plastic)
        return dem.layout(self.run["n"], n_pairs, n_wall, self.contacts.plastic)

    def restore(self, arrays: dict[str, np.ndarray], counters: dict) -> None:
        """Continue from what :meth:`saved` returned."""
        part = lambda prefix: {k[len(prefix):]: v for k, v in arrays.items()  # noqa: E731
                               if k.startswith(prefix)}
        self.state = np.ascontiguousarray(arrays["state"], dtype=np.float64)
        self.initial_energy[:] = arrays["initial_energy"]
        self.contacts.restore(part("contacts/"))
        self.stepper.restore(part("stepper/"))
        if self.recorder is not None:
            self.recorder.restore(part("recorder/"))
        self.step, self.rebuilds = int(counters["step"]), int(counters["rebuilds"])
        self.worst = float(counters["worst"])
        self.samples, self.states = int(counters["samples"]), int(counters["states"])
        self.status, self.finished = dem.DONE, False


@contextmanager
def interrupt_flag():
    """Within the block, the first SIGINT or SIGTERM sets a flag (call the yielded
    function: the signal's number, 0 before any) instead of raising; a second raises
    KeyboardInterrupt (SIGINT) or Terminated (SIGTERM) at once. Outside the main thread
    (no signal handlers there) the flag stays 0; an ignored signal stays ignored."""
    hit: list[int] = []
    if threading.current_thread() is not threading.main_thread():
        yield lambda: 0
        return

    def handler(signum, frame):
        if hit:
            raise Terminated("terminated (SIGTERM)") if signum == signal.SIGTERM \
                else KeyboardInterrupt
        hit.append(signum)

    # (an ignored signal stays ignored: a sweep's worker process ignores SIGINT)
    previous = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)
                if signal.getsignal(s) is not signal.SIG_IGN}
    try:
        yield lambda: hit[0] if hit else 0
    finally:
        for number, handler_before in previous.items():
            signal.signal(number, handler_before)
