"""One rule for the compiled kernels: numba's ``njit``, cached on disk where it can be.

The kernels of the exact closed loop (:mod:`quadlab.simulation._kernels`) and of the
probabilistic block engine (:mod:`quadlab.objectives.stochastic._kernels`) are made with
:func:`compiled`.  numba keeps their machine code beside the source (or in its user-wide
cache directory), so a machine's first process compiles and later ones load the code.  Where
numba finds no writable cache directory it refuses ``cache=True`` with a ``RuntimeError``;
the kernel is then compiled without the cache: each process pays the compile, nothing else
changes.

Only the kernel modules import this one (``import quadlab`` does not load numba).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar, cast

import numba

__all__ = ["compiled"]

_F = TypeVar("_F", bound=Callable[..., Any])


def compiled(signature: Any = None, **options: Any) -> Callable[[_F], _F]:
    """``numba.njit(signature, cache=True, **options)``, without the cache where numba has no
    writable cache directory; typed as keeping the function's signature.

    With a ``signature`` the kernel is compiled at once (when its module is imported);
    without one, at its first call, for the argument types of that call."""

    jit: Any = numba.njit

    def compile_it(function: _F) -> _F:
        try:
            return cast(_F, jit(signature, cache=True, **options)(function))
        except RuntimeError as exc:
            if "cannot cache" not in str(exc):
                raise
            return cast(_F, jit(signature, **options)(function))

    return compile_it
