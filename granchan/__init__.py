"""granchan: nonlinear stress waves in granular crystals.

A discrete-element solver for chains and packings of elastic beads that
reproduces Yang & Sutton (2015), "Nonlinear wave propagation in a hexagonally
packed granular channel under rotational dynamics", Int. J. Solids Struct.,
doi:10.1016/j.ijsolstr.2015.07.017, and goes past it.

Data flows one way: TOML file -> :mod:`granchan.model.config` -> :mod:`granchan.model.geometry`
(a :class:`~granchan.model.geometry.Packing`) -> :mod:`granchan.kernels` (via
:mod:`granchan.simulate`) -> run file (:mod:`granchan.io.runfile`) -> analysis,
fits and figures.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("granchan")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"

__all__ = ["__version__"]
