"""One place for the compiled-kernel flags and their on-disk cache.

Kernels are cached on disk (`cache=True`) so a second process starts without recompiling.
Numba keys a cached kernel on its own source file only: a kernel that calls (or inlines) a
kernel of another module keeps its stale machine code when only that other module changes.
That happened: the engine kept an earlier contact law after contact.py was corrected. So the
cache lives in a folder named for a digest of every kernel module's source (this file and
each module that imports it): `kneeexo/__pycache__/numba/kneeexo-<digest>/`, or under
NUMBA_CACHE_DIR when that is set. Any edit of a kernel module starts a new folder, and every
kernel recompiles once (about 40 s); old folders can be deleted.

fastmath stays off: it would let LLVM assume no NaN, and the engine's divergence checks rely
on NaN being seen. Set NUMBA_DISABLE_JIT=1 to run the kernels as plain Python (coverage).

`kernel` is for the simulation engine: allocation-free functions that only read and write
caller-owned arrays. It compiles without numba's reference-counting runtime (NRT): with it,
every array read out of the model and work named tuples costs an atomic reference-count
update, which was half of the step time (5.8 -> 2.9 us per step, measured). A `kernel` may
not create arrays. `njit` keeps the runtime for code that allocates (the exoskeleton).
The flags are in this file, so changing them changes the digest too.

`lanes` is for the population kernels (kneeexo.sim.population): the same flags plus
`noalias` on every array argument. Those kernels step LANES candidates at once in loops over
the lane axis; without noalias LLVM must prove at run time that no two of the dozen arrays a
lane loop touches overlap, and with 4 lanes per loop those checks cost more than the loop
(measured: 3.2 -> 0.9 ns per lane on a loop over eleven arrays). They are only ever called with
distinct arrays (every array of their named tuples is allocated on its own). numba has the
flag but does not expose it as an option, so it is mapped here; numba is pinned to 0.68.
Two more rules make those loops vector code: LLVM may not fully unroll a loop of 4 or more
trips (`-unroll-full-max-count=3`, set below for the process: numba turns off the SLP
vectorizer that would rebuild vectors from unrolled code, so an unrolled lane loop stays
scalar), and a lane loop writes each array at one row only and reads no other row of an array
it writes, using the flat scratch `t` (constant slot offsets) for anything else; otherwise
LLVM wants run-time overlap checks, which it refuses for a 4-trip loop. A term added where a
lane's condition holds is written `x[i, k] = x[i, k] + (g if c else -0.0)`, not
`x[i, k] = x[i, k] + g if c else x[i, k]`: LLVM drops the second form's store of the unchanged
value and makes the rest a masked store (vmaskmovpd), 3.3 times slower than a blend and a plain
store in a loop of such updates on Zen 3 (1.28 against 4.2 ns per row of 8 lanes). Adding -0.0
leaves every double as it is (+0.0, -0.0, inf and NaN included), so the numbers stay the
scalar engine's; a subtracted term uses +0.0 (x - 0.0 is x). The scalar engine's
loops run over array lengths (not fully unrolled either way) or 2-3 items, except one of 7 in
the mass matrix: its step time stays within the noise (2.33-2.38 us without the cap,
2.39-2.47 with, minimum of 15 runs; environment.md) and its results are bit-identical.
"""

from __future__ import annotations

import hashlib
import os
from functools import partial
from pathlib import Path

import llvmlite.binding as llvm
import numba
from numba.core import cpu, options

PACKAGE = Path(__file__).resolve().parent


def kernel_source_digest(package: Path = PACKAGE) -> str:
    """16 hex digits of SHA-256 over the kernel modules: this file and every module of the
    package that imports it (names and contents, in path order)."""
    h = hashlib.sha256()
    for path in sorted(package.rglob("*.py")):
        text = path.read_bytes()
        if path.name == "jit.py" or b"kneeexo.jit import" in text:
            h.update(path.relative_to(package).as_posix().encode() + b"\0" + text + b"\0")
    return h.hexdigest()[:16]


def kernel_cache_dir() -> Path:
    """The cache folder of this version of the kernels (see the module docstring)."""
    base = os.environ.get("NUMBA_CACHE_DIR") or str(PACKAGE / "__pycache__" / "numba")
    return Path(base) / f"kneeexo-{kernel_source_digest()}"


# numba reads CACHE_DIR when a cached function is decorated: before any kernel module loads
numba.config.CACHE_DIR = str(kernel_cache_dir())

njit = partial(numba.njit, cache=True, nogil=True, error_model="numpy")
kernel = partial(numba.njit, cache=True, nogil=True, error_model="numpy", _nrt=False)

llvm.set_option("kneeexo", "-unroll-full-max-count=3")
if not hasattr(cpu.CPUTargetOptions, "_noalias"):
    cpu.CPUTargetOptions._noalias = options.TargetOptions.Mapping("noalias")
lanes = partial(numba.njit, cache=True, nogil=True, error_model="numpy", _nrt=False,
                _noalias=True)


def lane_width(features: str) -> int:
    """Candidates per lane block for code generated with LLVM's feature string `features`
    ("+avx2,-avx512f,..."): 16 with AVX-512 (two 8-double vectors), else 8 (two AVX2 vectors).
    Two vectors per lane loop, not one: on a Zen 5 (AVX-512), six whole starts of the study
    took 15 % less time with 16 lanes than with 8 (environment.md, "On an AVX-512 CPU"). The
    width changes no number: every lane runs the scalar engine's operations on its own
    candidate (tests/test_population.py)."""
    return 16 if "+avx512f" in features.split(",") else 8


def _codegen_features() -> str:
    """The feature string numba generates code for: NUMBA_CPU_FEATURES when set (numba sets it
    to "" for NUMBA_CPU_NAME=generic), else the host's; numba's own rule. numba's cache index
    is keyed on the same string, so machine code of one width is never loaded for the other."""
    from numba.core.codegen import get_host_cpu_features
    if numba.config.CPU_FEATURES is not None:
        return numba.config.CPU_FEATURES
    return get_host_cpu_features()


LANES = lane_width(_codegen_features())  # candidates per lane block of the population engine


@kernel(inline="always")
def uidx(i):
    """i (>= 0) as an unsigned index. numba wraps a negative signed index around (a compare and
    an add on every access); an index read out of a table is signed, so the kernels cast the
    ones they know to be >= 0. Measured: 15 % of the muscle-path kernel."""
    return numba.uint64(i)
