"""granchan.kernels._jit: the one JIT policy of the kernels."""

import importlib
import pkgutil
from types import ModuleType

import numba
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
