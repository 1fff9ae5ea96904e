"""quadlab._compiled.compiled: numba's njit with the disk cache where numba can keep one, and
without it where it cannot (a function with no source file on disk has no cache locator)."""

from __future__ import annotations

import numba
import numpy as np
import pytest

from quadlab._compiled import compiled

SOURCE = "def total(x):\n    s = 0.0\n    for v in x:\n        s += v * v\n    return s\n"


def _uncacheable():
    """A function whose source is not a file: numba has no place for its cache."""
    space: dict = {}
    exec(compile(SOURCE, "<kernel>", "exec"), space)
    return space["total"]


def test_numba_refuses_to_cache_it():
    with pytest.raises(RuntimeError, match="cannot cache"):
        numba.njit(cache=True)(_uncacheable())


@pytest.mark.parametrize("signature", [None, numba.float64(numba.float64[:])])
def test_compiled_without_a_cache_still_compiles(signature):
    kernel = compiled(signature)(_uncacheable())
    x = np.arange(5.0)
    assert kernel(x) == pytest.approx(float(x @ x)) and type(kernel._cache).__name__ == "NullCache"


def test_compiled_with_a_cache_keeps_it():
    from quadlab.objectives.stochastic import _kernels

    assert _kernels.gauss_seidel._cache.__class__.__name__ == "FunctionCache"
