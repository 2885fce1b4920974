"""The experiment as data: TOML -> validated config -> packing -> contact coefficients.

- :mod:`~granchan.model.schema`: every config key, its type, default and check;
- :mod:`~granchan.model.config`: reading TOML (plus ``--set`` overrides) into a
  frozen :class:`~granchan.model.config.Config`;
- :mod:`~granchan.model.materials`: named materials and per-particle assignment;
- :mod:`~granchan.model.geometry`: packings (positions, radii, masses, walls,
  sensors) for every geometry kind (:mod:`~granchan.model.geometry3`: the 3D
  lattices sc, fcc, hcp and the plane lifted into space);
- :mod:`~granchan.model.precompress`: the static pre-compressed equilibrium;
- :mod:`~granchan.model.contact`: contact coefficients (Eqs 4-16) per pair and
  per bead-wall contact, and the restitution <-> damping conversion.

Nothing here imports the kernels, the run file or anything downstream.
"""
