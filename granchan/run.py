"""The one run type, :class:`Run`: what a simulation returns and what a run file reads back.

:func:`granchan.simulate` (:func:`granchan.simulation.simulate`), the ensembles
and :func:`granchan.open_run` (:func:`granchan.io.runfile.read_run`) all give
a ``Run``, so analysis, fits and figures never ask which one they got. The
run file's layout is :mod:`granchan.io.runfile`'s (docs/runfile.md); this
module holds only the type, so importing it pulls in no HDF5 and no Numba.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from granchan.io.contacts import ContactFrames
from granchan.model.config import Config
from granchan.model.geometry import Packing


@dataclass
class Run:
    """One run: its config, its packing and everything it computed.

    Shapes: N particles, T saved states, Ts sensor samples, S sensors.
    ``packing`` is the initial state (positions, velocities, radii, masses,
    per-particle E and nu, walls, sensors); ``path`` is the run file it was
    read from (None for a run in memory); ``attrs`` the run file's root
    attributes (computed from the config for a run in memory).

    Attributes:
        config: the resolved config the run was made from.
        packing: the initial state (granchan.model.geometry.Packing).
        dt: [s] the time step.
        duration: [s] the simulated time.
        steps: the number of time steps taken.
        time: (T,) [s] the saved states' times (every ``solver.output_every`` steps).
        position: (T, N, 2) [m] (3D: (T, N, 3)); particle 0 is the striker.
        velocity: (T, N, 2) [m/s] (3D: (T, N, 3)).
        angle: (T, N) [rad] (3D: each bead's rotation angle since t = 0, 2 atan2(|q_xyz|, |q_w|)).
        omega: (T, N) [rad/s] (3D: (T, N, 3), in the lab frame).
        sensor_time: (Ts,) [s] (every ``solver.sensor_every`` steps).
        sensor_force: (Ts, S) [N] the compressive force through each sensor bead.
        energy: each ledger term, (Ts,) [J] (docs/runfile.md).
        initial_energy: [J] E0.
        status: "complete", or "unstable" for a run that stopped early.
        message: why an unstable run stopped ("" otherwise).
        contacts: every saved state's contacts (granchan.io.contacts.ContactFrames)
            with ``output.contacts = true``, else None.
        path: the run file it was read from (None for a run in memory, saved or not).
        orientation: 3D only: (T, N, 4) [1] each bead's orientation, a unit quaternion
            (w, x, y, z), the identity at t = 0 (None in 2D).
    """

    config: Config
    packing: Packing
    dt: float                         # [s]
    duration: float                   # [s]
    steps: int
    time: np.ndarray                  # (T,) [s]
    position: np.ndarray              # (T, N, 2) [m]
    velocity: np.ndarray              # (T, N, 2) [m/s]
    angle: np.ndarray                 # (T, N) [rad]
    omega: np.ndarray                 # (T, N) [rad/s]
    sensor_time: np.ndarray           # (Ts,) [s]
    sensor_force: np.ndarray          # (Ts, S) [N]
    energy: dict[str, np.ndarray]     # each (Ts,) [J]
    initial_energy: float             # [J]
    status: str = "complete"          # or "unstable"
    message: str = ""
    max_overlap_ratio: float = 0.0
    rebuilds: int = 0
    extras: dict = field(default_factory=dict)   # integrator, threads
    contacts: ContactFrames | None = None        # output.contacts (granchan.io.contacts)
    path: Path | None = None
    orientation: np.ndarray | None = None        # (T, N, 4) unit quaternions (w, x, y, z), 3D
    _attrs: dict | None = field(default=None, repr=False)

    @property
    def complete(self) -> bool:
        return self.status == "complete"

    def __repr__(self) -> str:
        """One line (not the arrays): name, status, sizes, steps, E0, where from."""
        status = self.status if not self.message else f"{self.status}: {self.message}"
        return (f"<Run {self.config.name!r} ({self.config.geometry.kind}), {status}: "
                f"{len(self.packing.radius)} particles, {self.steps} "
                f"{self.extras.get('integrator', self.config.solver.integrator)} steps of "
                f"{self.dt:g} s; {len(self.time)} saved states, {len(self.sensor_time)} "
                f"samples of {self.sensor_force.shape[1] if self.sensor_force.ndim == 2 else 0}"
                f" sensors; E0 = {self.initial_energy:.4g} J; "
                f"{'in memory' if self.path is None else f'from {self.path}'}>")

    @property
    def dimension(self) -> int:
        """2 or 3 (geometry.dimension): the length of a position."""
        return self.packing.dimension

    @property
    def attrs(self) -> dict:
        """The run file's root attributes (module docstring)."""
        if self._attrs is None:
            from granchan.io.runfile import root_attributes

            self._attrs = root_attributes(self)
        return self._attrs

    @property
    def config_text(self) -> str:
        """The resolved config as TOML (what the run file records)."""
        return self.config.toml

    # the packing's per-particle arrays, as a run file names them
    @property
    def radius(self) -> np.ndarray:
        return self.packing.radius

    @property
    def mass(self) -> np.ndarray:
        return self.packing.mass

    @property
    def inertia(self) -> np.ndarray:
        return self.packing.inertia

    @property
    def youngs_modulus(self) -> np.ndarray:
        return self.packing.youngs_modulus

    @property
    def poisson_ratio(self) -> np.ndarray:
        return self.packing.poisson_ratio

    @property
    def initial_position(self) -> np.ndarray:
        return self.packing.position

    @property
    def sensor_particle(self) -> np.ndarray:
        return self.packing.sensors

    @property
    def ledger_total(self) -> np.ndarray:
        e = self.energy
        return (e["translational_kinetic"] + e["rotational_kinetic"] + e["normal_elastic"]
                + e["tangential_elastic"] + e["normal_damping_loss"]
                + e["tangential_damping_loss"] + e["friction_loss"] - e["stiffness_work"]
                + e["plastic_loss"])

    @property
    def closure_error(self) -> float:
        """max |ledger total - E0| / E0 over the run."""
        if self.initial_energy <= 0.0 or len(self.sensor_time) == 0:
            return 0.0
        return float(np.max(np.abs(self.ledger_total - self.initial_energy))
                     / self.initial_energy)

    def save(self, path: str | Path, extra_attrs: dict | None = None) -> Path:
        """Write this run to a run file at ``path`` (atomically); returns the path."""
        from granchan.io.runfile import write_run

        return write_run(path, self.config, self, extra_attrs)


def rotation_angle(orientation: np.ndarray) -> np.ndarray:
    """(..., 4) unit quaternions (w, x, y, z) -> (...) rotation angles in [0, pi] [rad]."""
    return 2.0 * np.arctan2(np.linalg.norm(orientation[..., 1:], axis=-1),
                            np.abs(orientation[..., 0]))
