"""The one JIT policy every granchan kernel uses.

``cache=True``: compiled machine code is kept on disk (``__pycache__`` beside
the source, or ``NUMBA_CACHE_DIR``), so only the first run after an install
pays the compile time. ``fastmath=False``: results must be reproducible bit
for bit and the energy ledger must close to round-off; reassociation would
break both. ``error_model="numpy"``: a division by zero gives inf/nan (which
the time loop detects and reports) instead of a Python exception inside the
hot loop. ``nogil=True``: kernels can run in threads (sweeps, fits).

Use as ``@jit`` or with extra numba.njit options, e.g. ``@jit(forceinline=True)``
for the scalar helpers of a hot loop (compiled once, inlined by LLVM: the
contact law) or ``@jit(inline="always")`` for a helper that takes arrays
(inlined into Numba's IR and typed again in every caller; free of reference
counting only in a caller compiled with :func:`jit_borrowing`). An extra option
may not override the policy (that raises TypeError): a kernel that must
differ says so in its own code.
"""

import hashlib
from pathlib import Path

import numba
import numba.core.compiler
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
    """Make the on-disk cache of every kernel in ``namespace`` depend on ``modules``' sources,
    by content only.

    Numba stamps a cached kernel with its own file's mtime and size, and keeps
    it while those are unchanged, even when a kernel it calls (and compiles
    in) lives in another file that changed: e.g. ``dem.evaluate`` and
    ``law.contact_law`` inside the time loops. The stamp is replaced by a
    sha256 digest of the listed files' contents (the module's own file among
    them), so such a cache is stale when any of them changes and is compiled
    afresh, never run old, while a fresh clone, a checkout or a branch switch
    that leaves the contents as they were keeps the cache (an mtime would
    throw it away).

    Only the kernels defined in that namespace's module are stamped (not those
    it imported); each records the modules in ``_stamped_with``
    (tests/test_jit.py checks that every kernel module names all it builds on
    and that no stamp holds an mtime).
    """
    digest = hashlib.sha256(b"".join(Path(m.__file__).read_bytes() for m in modules)).hexdigest()
    for value in namespace.values():
        cache_file = getattr(getattr(value, "_cache", None), "_cache_file", None)
        if isinstance(value, CPUDispatcher) and hasattr(cache_file, "_source_stamp") and \
                value.py_func.__module__ == namespace["__name__"]:
            cache_file._source_stamp = ("sha256", digest)
            value._stamped_with = frozenset(m.__name__ for m in modules)


class _NoAliasCompiler(numba.core.compiler.Compiler):
    """Numba's standard pipeline with the ``noalias`` flag set (see :func:`jit_noalias`)."""

    def define_pipelines(self):
        self.state.flags.noalias = True  # a fresh Flags per compilation (dispatcher)
        return super().define_pipelines()


class _BorrowingCompiler(numba.core.compiler.Compiler):
    """Numba's standard pipeline without its reference counting (see :func:`jit_borrowing`)."""

    def __init__(self, typingctx, targetctx, library, args, return_type, flags, locals):
        flags.nrt = False  # (read when the target context is made, before the pipelines)
        super().__init__(typingctx, targetctx, library, args, return_type, flags, locals)


class _NoAliasBorrowingCompiler(_BorrowingCompiler, _NoAliasCompiler):
    """Both: ``noalias`` and no reference counting (``jit_noalias(borrowing=True)``)."""


def jit_borrowing(function=None, **extra):
    """:func:`jit` for a kernel that takes arrays and only reads and writes their elements,
    compiled without Numba's reference counting (NRT): it borrows its caller's references.

    With NRT, every array a function passes to an IR-inlined helper
    (``inline="always"``) is incref'd and decref'd around it, with atomic
    operations that Numba's reference pruning keeps where the code branches:
    written as helpers, the contact bookkeeping of ``dem.evaluate`` made a run
    40-75% slower; without NRT the same helpers cost nothing
    (docs/kernels.md). Such a kernel may not allocate an array, nor return
    one: Numba refuses to compile an allocation without NRT.
    """
    return jit(function, pipeline_class=_BorrowingCompiler, **extra)


def jit_noalias(function=None, borrowing=False, **extra):
    """:func:`jit` for a kernel whose array arguments never overlap one that it writes.

    Numba marks the data pointers of such a function's arguments LLVM
    ``noalias`` (as it does for a ``prange`` body it finds alias-free), so
    LLVM vectorizes its loops without runtime overlap checks. The caller
    promises that no array it writes shares memory with another argument:
    a broken promise gives wrong numbers, not an error. ``borrowing``: also
    without reference counting, as :func:`jit_borrowing`.
    """
    compiler = _NoAliasBorrowingCompiler if borrowing else _NoAliasCompiler
    return jit(function, pipeline_class=compiler, **extra)


def uncached(kernel):
    """A fresh, uncached dispatcher of ``kernel``'s source with its options and pipeline,
    for inspecting its machine code (Numba disables ``inspect_asm`` for cached code)."""
    options = {**kernel.targetoptions, "cache": False}
    options.pop("nopython", None)  # (njit sets it)
    return numba.njit(kernel.py_func, pipeline_class=kernel._compiler.pipeline_class, **options)
