"""granchan.kernels._jit: the one JIT policy of the kernels."""

import importlib
import pkgutil
from types import ModuleType

import numba
import numpy as np
import pytest
from numba.core.registry import CPUDispatcher

import granchan.kernels
from granchan.kernels import _jit


def test_jit_passes_extra_options_on():
    def twice(values):
        total = 0.0
        for k in numba.prange(values.shape[0]):
            total += 2.0 * values[k]
        return total

    kernel = _jit.jit(parallel=True)(twice)
    assert kernel.targetoptions["parallel"] is True
    assert _jit.jit(twice, inline="always").targetoptions["inline"] == "always"
    assert kernel.targetoptions["nogil"] is True and type(kernel._cache).__name__ != "NullCache"


def test_jit_refuses_to_override_the_policy():
    with pytest.raises(TypeError, match="fastmath"):
        _jit.jit(fastmath=True)


def _kernel_modules():
    return {info.name: importlib.import_module(f"granchan.kernels.{info.name}")
            for info in pkgutil.iter_modules(granchan.kernels.__path__)}


def _builds_on(module, modules):
    """The kernel modules ``module`` imports (modules, or kernels from them), transitively."""
    found, todo = set(), [module]
    while todo:
        for value in vars(todo.pop()).values():
            name = value.__name__ if isinstance(value, ModuleType) else \
                value.py_func.__module__ if isinstance(value, CPUDispatcher) else None
            if name in modules and name not in found:
                found.add(name)
                todo.append(modules[name])
    return found


def test_every_kernel_cache_follows_the_files_it_compiles_in():
    # Numba keeps a cached kernel while its own file is unchanged; a kernel that
    # inlines (or calls) kernels of other files must fold their sources into its
    # stamp, or an edit of e.g. kernels/plastic.py leaves old machine code running
    modules = {m.__name__: m for m in _kernel_modules().values()}
    checked = 0
    for name, module in modules.items():
        needs = _builds_on(module, modules) - {name}
        for value in vars(module).values():
            if isinstance(value, CPUDispatcher) and value.py_func.__module__ == name and needs:
                stamped = getattr(value, "_stamped_with", frozenset())
                assert needs <= stamped, (name, value.__name__, sorted(needs - stamped))
                checked += 1
    assert checked > 20


def test_no_kernel_cache_is_stamped_with_an_mtime():
    # content stamps: a fresh clone, a checkout or a branch switch that leaves a file's
    # contents as they were keeps its compiled kernels
    stamped = 0
    for module in _kernel_modules().values():
        for value in vars(module).values():
            cache_file = getattr(getattr(value, "_cache", None), "_cache_file", None)
            if isinstance(value, CPUDispatcher) and hasattr(cache_file, "_source_stamp") \
                    and value.py_func.__module__ == module.__name__:
                assert cache_file._source_stamp[0] == "sha256", (module.__name__,
                                                                 value.__name__)
                stamped += 1
    assert stamped > 20


_HITS = """
from granchan.kernels import plastic
plastic.hertz_elastic(1e-6, 1e10)
print(sum(plastic.hertz_elastic.stats.cache_hits.values()))
"""


def test_touching_a_kernel_file_keeps_its_cache(tmp_path):
    import os
    import subprocess
    import sys

    from granchan.kernels import plastic

    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    run = lambda: subprocess.run([sys.executable, "-c", _HITS], env=env, check=True,  # noqa: E731
                                 capture_output=True, text=True).stdout.split()[-1]
    assert run() == "0"  # compiled into the empty cache
    before = os.stat(plastic.__file__)
    try:
        os.utime(plastic.__file__, (before.st_atime, before.st_mtime + 3600))
        assert run() == "1"  # loaded: the contents did not change
    finally:
        os.utime(plastic.__file__, (before.st_atime, before.st_mtime))



def _scatter(values, k, add):
    if add > 0.0:
        values[k] += add
    else:
        values[k] -= add


_helper = numba.njit(_scatter, inline="always")


def _scatter_all(values, adds):
    for k in range(adds.shape[0]):
        if adds[k] != 0.0:
            _helper(values, k % values.shape[0], adds[k])
    return values[0]


def test_a_borrowing_kernel_reads_and_writes_its_arrays_without_nrt():
    kernel = _jit.uncached(_jit.jit_borrowing(_scatter_all))
    values = np.zeros(3)
    assert kernel(values, np.array([1.0, -2.0, 0.0, 4.0])) == 5.0
    assert list(values) == [5.0, 2.0, 0.0]
    text = kernel.inspect_llvm(kernel.signatures[0])
    assert "NRT_incref" not in text.split("cpython")[0]  # (the kernel, not its wrapper)


def _allocates(n):
    return np.zeros(n)


def test_a_borrowing_kernel_may_not_allocate():
    with pytest.raises(numba.core.errors.TypingError, match="array passed into the function"):
        _jit.uncached(_jit.jit_borrowing(_allocates))(3)


def test_the_contact_loops_borrow():
    # their bookkeeping helpers take arrays: with reference counting a run was 40-75%
    # slower (docs/kernels.md, "One bookkeeping for pairs and walls")
    from granchan.kernels import dem, dem3, lane_law
    for kernel in (dem.evaluate, dem3.evaluate3, lane_law.pairs, lane_law.walls):
        assert issubclass(kernel._compiler.pipeline_class, _jit._BorrowingCompiler), kernel


def test_the_time_loops_per_step_kernels_borrow():
    # each call of a kernel compiled with NRT counts references on every array it is
    # passed or unpacks from a tuple: 58% of a one-lane ensemble run and 13% of a single
    # Verlet run went to NRT_incref / NRT_decref (docs/kernels.md, "Reference counts
    # in the time loops")
    from granchan.kernels import dem, ensemble, record3, verlet, verlet3
    kernels = (ensemble.integrate, ensemble.integrate_verlet, dem.record_step,
               dem.record_sample, dem.store_energy, verlet.kick_drift, verlet.correct,
               verlet.correct_kick, verlet.truncation_rates, verlet._record,
               verlet3.kick_drift3, verlet3.correct3, verlet3.correct_kick3,
               verlet3.truncation_rates3, verlet3.record_corrected3, record3.record_step3,
               record3.store_energy3, record3.normalise_orientations,
               record3.orientation_rates)
    for kernel in kernels:
        assert issubclass(kernel._compiler.pipeline_class, _jit._BorrowingCompiler), kernel
