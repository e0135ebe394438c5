"""One place for the compiled-kernel flags.

Kernels are cached on disk (`cache=True`) so a second process starts without recompiling; the
cache folder is numba's default (`__pycache__` beside each module) unless NUMBA_CACHE_DIR is
set. fastmath stays off: it would let LLVM assume no NaN, and the engine's divergence checks
rely on NaN being seen. Set NUMBA_DISABLE_JIT=1 to run the kernels as plain Python (coverage).
"""

from __future__ import annotations

from functools import partial

import numba

njit = partial(numba.njit, cache=True, nogil=True, error_model="numpy")
