"""Optional compilation of the numeric kernels with numba.

``njit`` compiles a function with ``numba.njit(cache=True)`` when numba is
installed and ``ROTOR_RIG_NO_JIT`` is not set, and leaves it as plain Python
otherwise: the kernels are written in the subset both run, so the project
works (slower) without numba and the tests can compare the two.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any, TypeVar

F = TypeVar("F", bound=Callable[..., Any])

try:
    if os.environ.get("ROTOR_RIG_NO_JIT"):
        raise ImportError("disabled by ROTOR_RIG_NO_JIT")
    import numba as _numba

    JIT = True
except ImportError:
    _numba = None
    JIT = False


def njit(fn: F) -> F:
    """Compile ``fn`` (no Python objects, IEEE arithmetic: no fastmath) if numba is here."""
    if _numba is None:
        return fn
    return _numba.njit(cache=True, fastmath=False)(fn)  # type: ignore[no-any-return]
