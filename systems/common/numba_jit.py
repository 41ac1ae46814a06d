"""The project's numba decorator: ``jit`` = ``numba.njit(cache=True, nogil=True)``.

Shared by the compiled kernels of several packages (``systems/tp``, ``systems/dlo``, ...):
on-disk caching (a second process loads the machine code instead of compiling it), the GIL
released inside the kernels, no fast-math (NaN and inf keep their IEEE meaning). Where no
cache directory is writable the kernels are compiled in memory, with a warning; where numba
is absent (``AVAILABLE`` False) the plain Python function is returned.
"""

from __future__ import annotations

import warnings
from typing import Any

try:  # pragma: no cover - exercised through AVAILABLE
    import numba
except ImportError:  # pragma: no cover
    numba = None

__all__ = ["AVAILABLE", "jit"]

AVAILABLE = numba is not None


def jit(fn: Any) -> Any:
    """``numba.njit(cache=True, nogil=True)`` (in memory where no cache is writable)."""
    if numba is None:  # pragma: no cover
        return fn
    try:
        return numba.njit(cache=True, nogil=True)(fn)
    except RuntimeError:  # pragma: no cover - no cache locator
        warnings.warn(f"numba cannot cache {fn.__module__}.{fn.__qualname__} (no writable "
                      "cache directory; set NUMBA_CACHE_DIR): it is compiled in every "
                      "process", stacklevel=2)
        return numba.njit(cache=False, nogil=True)(fn)
