"""granchan.kernels._jit: the one JIT policy of the kernels."""

import numba
import pytest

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
