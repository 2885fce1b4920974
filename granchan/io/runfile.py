"""The HDF5 run file: write it atomically, read it back, version it.

Schema (version 1; docs/runfile.md has the full table):

    /                       attrs: schema_version, granchan_version, config (resolved
                            TOML), config_source, name, created, dt, duration, steps,
                            status ("complete" | "unstable"), message, integrator
                            ("rk4" | "verlet"), threads (of the force kernel),
                            output_every, sensor_every, axial_damping, restitution,
                            numba_version, rebuilds, static_load [N],
                            disorder_seed (when radii or gaps are drawn at random)
    /particles/{radius, mass, inertia, youngs_modulus, poisson_ratio} (N,)
    /particles/initial_position (N, 2)
    /particles/material_index (N,)  attr material_names (granchan.model.materials)
    /walls/passes_striker (W,) 1 for the precompression stop (granchan.model.precompress)
    /walls/{point, normal} (W, 2)
    /time (T,)
    /state/{position (T, N, 2), velocity (T, N, 2), angle (T, N), omega (T, N)}
    /sensors/time (Ts,), /sensors/particle (S,) 0-based, /sensors/bead (S,),
    /sensors/force (Ts, S) [N]
    /energy/<term> (Ts,) [J]   attrs: initial_energy, closure_error
    /contacts/{offset (T+1,), pair (C, 2), normal_force, tangential_force, overlap (C,)}
                            only with output.contacts = true (granchan.io.contacts)

Particle 0 is the striker. Every dataset carries a ``units`` attribute. The
file is written under a temporary name in the same folder and renamed when
complete, so a file with the final name is never half-written. Datasets are
written without timestamps, so the same config gives the same data.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from pathlib import Path

import h5py
import numba
import numpy as np

from granchan import __version__
from granchan.model.config import Config
from granchan.model.contact import restitution_from_damping
from granchan.errors import InputError
from granchan.kernels.dem import ENERGY_TERMS
from granchan.io.atomic import atomic_path

SCHEMA_VERSION = 1
REQUIRED = ("particles/radius", "particles/mass", "time", "state/position", "sensors/time",
            "sensors/particle", "sensors/force") + tuple(f"energy/{t}" for t in ENERGY_TERMS)


def _created() -> str:
    # SOURCE_DATE_EPOCH (reproducible-builds convention) pins the timestamp.
    stamp = os.environ.get("SOURCE_DATE_EPOCH")
    seconds = float(stamp) if stamp else time.time()
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(seconds))


def write_run(path: str | Path, config: Config, result, extra_attrs: dict | None = None) -> Path:
    """Write a RunResult to ``path`` (atomically); returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    packing = result.packing
    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w", track_order=True) as f:
            attrs = {
                "schema_version": SCHEMA_VERSION,
                "granchan_version": __version__,
                "config": config.toml,
                "config_source": config.source,
                "name": config.name,
                "created": _created(),
                "dt": result.dt,
                "duration": result.duration,
                "steps": result.steps,
                "status": result.status,
                "message": result.message,
                "integrator": result.extras.get("integrator", config.solver.integrator),
                "threads": result.extras.get("threads", 1),
                "output_every": config.solver.output_every,
                "sensor_every": config.solver.sensor_every,
                "axial_damping": config.contact.axial_damping,
                "restitution": restitution_from_damping(config.contact.axial_damping,
                                                        config.contact.damping_mass),
                "numba_version": numba.__version__,
                "rebuilds": result.rebuilds,
                "max_overlap_ratio": result.max_overlap_ratio,
            }
            attrs.update(_beyond_paper_attrs(config, packing))
            attrs.update(extra_attrs or {})
            for key, value in attrs.items():
                f.attrs[key] = value

            def put(name, data, units, **kw):
                ds = f.create_dataset(name, data=np.asarray(data), track_times=False, **kw)
                ds.attrs["units"] = units
                return ds

            put("particles/radius", packing.radius, "m")
            put("particles/mass", packing.mass, "kg")
            put("particles/inertia", packing.inertia, "kg m^2")
            put("particles/youngs_modulus", packing.youngs_modulus, "Pa")
            put("particles/poisson_ratio", packing.poisson_ratio, "1")
            put("particles/initial_position", packing.position, "m")
            put("walls/point", packing.wall_point.reshape(-1, 2), "m")
            put("walls/normal", packing.wall_normal.reshape(-1, 2), "1")
            if packing.material_index is not None:
                put("particles/material_index", packing.material_index, "1")
                f["particles"].attrs["material_names"] = list(packing.material_names)
            if packing.wall_passes_striker is not None:
                put("walls/passes_striker", packing.wall_passes_striker.astype(np.int8), "1")
            put("time", result.time, "s")
            put("state/position", result.position, "m")
            put("state/velocity", result.velocity, "m/s")
            put("state/angle", result.angle, "rad")
            put("state/omega", result.omega, "rad/s")
            put("sensors/time", result.sensor_time, "s")
            put("sensors/particle", packing.sensors, "1")
            put("sensors/bead", packing.sensors, "1")
            put("sensors/force", result.sensor_force, "N")
            for term in ENERGY_TERMS:
                put(f"energy/{term}", result.energy[term], "J")
            f["energy"].attrs["initial_energy"] = result.initial_energy
            f["energy"].attrs["closure_error"] = result.closure_error
            if result.extras.get("contacts") is not None:  # output.contacts (io/contacts.py)
                from granchan.io.contacts import write_contacts
                write_contacts(f, result.extras["contacts"], put)
    if config.resolved.get("output", {}).get("xdmf", True):
        from granchan.io.export import write_xdmf  # export reads run files: import it late
        write_xdmf(path)  # RUN.xdmf beside RUN.h5, for ParaView (docs/geometries.md)
    return path


def _beyond_paper_attrs(config: Config, packing) -> dict:
    """Root attributes of the set-ups beyond the paper: the disorder seed, the static load.

    disorder_seed is written when the config draws random radii or gaps
    (geometry.radius_spread, geometry.max_gap); the same seed rebuilds the
    same packing. static_load [N]: the precompression the packing was relaxed
    under (0 when barely touching).
    """
    geometry = config.resolved["geometry"]
    attrs = {"static_load": float(getattr(packing, "static_load", 0.0))}
    if geometry.get("radius_spread") or geometry.get("max_gap"):
        attrs["disorder_seed"] = int(geometry["seed"])
    return attrs


@dataclass
class Run:
    """A run file read back into memory (see the module docstring for shapes)."""

    path: Path
    attrs: dict
    radius: np.ndarray
    mass: np.ndarray
    inertia: np.ndarray
    initial_position: np.ndarray
    youngs_modulus: np.ndarray
    poisson_ratio: np.ndarray
    time: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    angle: np.ndarray
    omega: np.ndarray
    sensor_time: np.ndarray
    sensor_particle: np.ndarray
    sensor_force: np.ndarray
    energy: dict
    initial_energy: float

    @property
    def config_text(self) -> str:
        return self.attrs["config"]

    @property
    def complete(self) -> bool:
        return self.attrs.get("status") == "complete"


def read_run(path: str | Path, *, states: bool = True) -> Run:
    """Read a granchan run file; InputError (one line) if it is not one.

    states=False skips /state (large) and returns empty arrays for it.
    """
    path = Path(path)
    if not path.exists():
        raise InputError(f"{path}: no such run file")
    try:
        f = h5py.File(path, "r")
    except OSError:
        raise InputError(f"{path}: not an HDF5 file (expected a granchan run file)") from None
    with f:
        if "granchan_version" not in f.attrs or "config" not in f.attrs:
            raise InputError(f"{path}: not a granchan run file (no granchan_version/config "
                             "attributes)")
        for name in REQUIRED:
            if name not in f:
                raise InputError(f"{path}: not a complete granchan run file: missing /{name}")
        attrs = {k: (v.decode() if isinstance(v, bytes) else v) for k, v in f.attrs.items()}
        attrs = {k: (v.item() if isinstance(v, np.generic) else v) for k, v in attrs.items()}
        empty2 = np.zeros((0, 0, 2))
        get = lambda name: f[name][()]  # noqa: E731
        return Run(
            path=path, attrs=attrs,
            radius=get("particles/radius"), mass=get("particles/mass"),
            inertia=get("particles/inertia") if "particles/inertia" in f else None,
            initial_position=(get("particles/initial_position") if "particles/initial_position"
                              in f else get("state/position")[0]),
            youngs_modulus=(get("particles/youngs_modulus") if "particles/youngs_modulus" in f
                            else None),
            poisson_ratio=(get("particles/poisson_ratio") if "particles/poisson_ratio" in f
                           else None),
            time=get("time"),
            position=get("state/position") if states else empty2,
            velocity=get("state/velocity") if states else empty2,
            angle=get("state/angle") if states else np.zeros((0, 0)),
            omega=get("state/omega") if states else np.zeros((0, 0)),
            sensor_time=get("sensors/time"), sensor_particle=get("sensors/particle"),
            sensor_force=get("sensors/force"),
            energy={t: get(f"energy/{t}") for t in ENERGY_TERMS},
            initial_energy=float(f["energy"].attrs.get("initial_energy", np.nan)),
        )
