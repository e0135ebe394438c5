"""One place for the compiled-kernel flags.

Kernels are cached on disk (`cache=True`) so a second process starts without recompiling; the
cache folder is numba's default (`__pycache__` beside each module) unless NUMBA_CACHE_DIR is
set. fastmath stays off: it would let LLVM assume no NaN, and the engine's divergence checks
rely on NaN being seen. Set NUMBA_DISABLE_JIT=1 to run the kernels as plain Python (coverage).

`kernel` is for the simulation engine: allocation-free functions that only read and write
caller-owned arrays. It compiles without numba's reference-counting runtime (NRT): with it,
every array read out of the model and work named tuples costs an atomic reference-count
update, which was half of the step time (5.8 -> 2.9 us per step, measured). A `kernel` may
not create arrays. `njit` keeps the runtime for code that allocates (the exoskeleton).
Numba's cache key does not include these flags: after changing them, clear the caches
(`find . -name '*.nbi' -delete`).
"""

from __future__ import annotations

from functools import partial

import numba

njit = partial(numba.njit, cache=True, nogil=True, error_model="numpy")
kernel = partial(numba.njit, cache=True, nogil=True, error_model="numpy", _nrt=False)


@kernel(inline="always")
def uidx(i):
    """i (>= 0) as an unsigned index. numba wraps a negative signed index around (a compare and
    an add on every access); an index read out of a table is signed, so the kernels cast the
    ones they know to be >= 0. Measured: 15 % of the muscle-path kernel."""
    return numba.uint64(i)
