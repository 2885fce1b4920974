"""The one JIT policy every granchan kernel uses.

``cache=True``: compiled machine code is kept on disk (``__pycache__`` beside
the source, or ``NUMBA_CACHE_DIR``), so only the first run after an install
pays the compile time. ``fastmath=False``: results must be reproducible bit
for bit and the energy ledger must close to round-off; reassociation would
break both. ``error_model="numpy"``: a division by zero gives inf/nan (which
the time loop detects and reports) instead of a Python exception inside the
hot loop. ``nogil=True``: kernels can run in threads (sweeps, fits).

Use as ``@jit`` or with extra numba.njit options, e.g. ``@jit(inline="always")``
for small helpers of a hot loop or ``@jit(parallel=True)``. An extra option
may not override the policy (that raises TypeError): a kernel that must
differ says so in its own code.
"""

import hashlib
from pathlib import Path

import numba
from numba.core.registry import CPUDispatcher

POLICY = dict(cache=True, fastmath=False, error_model="numpy", nogil=True)


def jit(function=None, **extra):
    """numba.njit with granchan's policy plus ``extra`` options (never silently dropped)."""
    clash = sorted(set(extra) & set(POLICY))
    if clash:
        raise TypeError(f"granchan.kernels._jit.jit: {', '.join(clash)} is fixed by the "
                        f"policy {POLICY}; pass it to numba.njit directly if a kernel must "
                        "differ")
    options = {**POLICY, **extra}
    if function is None:
        return lambda f: numba.njit(f, **options)
    return numba.njit(function, **options)


def stamp_with_sources(namespace: dict, *modules) -> None:
    """Make the on-disk cache of every kernel in ``namespace`` depend on ``modules``' sources.

    Numba keeps a cached kernel while its own file is unchanged, even when a
    kernel it calls (and compiles in) lives in another file that changed:
    e.g. ``dem.evaluate`` and ``law.contact_law`` inside the time loops.
    Folding a digest of those files into each kernel's cache stamp makes such
    a cache stale, so it is compiled afresh, never run old.
    """
    digest = hashlib.sha256(b"".join(Path(m.__file__).read_bytes() for m in modules)).hexdigest()
    for value in namespace.values():
        cache_file = getattr(getattr(value, "_cache", None), "_cache_file", None)
        if isinstance(value, CPUDispatcher) and hasattr(cache_file, "_source_stamp"):
            cache_file._source_stamp = (cache_file._source_stamp, digest)
