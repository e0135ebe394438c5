"""The same optimization on another CPU (kneeexo.portable).

A stand-in for another machine on this one: numba generating code for a generic x86-64 CPU
(SSE2 only: no AVX, no FMA), OpenBLAS told to use another CPU's kernels, glibc told the CPU has
no FMA. Each of these changes the last bits of what it computes (OpenBLAS: pycma's search;
glibc: 0.07 % of exp values; see kneeexo.portable); a short optimization run under the stand-in
must still give the host's numbers bit for bit.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from kneeexo.portable import PINNED_ENV, numerics_report, pins_apply, run_pinned

pytestmark = pytest.mark.skipif(not pins_apply(), reason="the pins are for x86-64 Linux")


def test_the_child_runs_with_the_pins_and_this_process_is_unchanged() -> None:
    before = dict(os.environ)
    report = run_pinned(numerics_report)
    assert report["pinned"] and report["environment"] == PINNED_ENV
    assert report["openblas_core"] == PINNED_ENV["OPENBLAS_CORETYPE"]
    assert not {"X86_V4", "AVX512_ICL", "AVX512_SPR"} & set(report["numpy_dispatch_active"])
    assert dict(os.environ) == before


def _optimize(tmp: Path, name: str, extra_env: dict[str, str]) -> dict[str, object]:
    out = tmp / name
    env = {**os.environ, **extra_env}
    # the scalar engine: the stand-in compiles its kernels afresh, and the population
    # engine's walks are the scalar engine's bit for bit (tests/test_population.py)
    config = tmp / "scalar.yaml"
    config.write_text("optimization:\n  engine: scalar\n")
    subprocess.run([sys.executable, "-m", "kneeexo", "optimize", "--generations", "3",
                    "--duration", "1.5", "--workers", "1", "--config", str(config),
                    "--out", str(out)],
                   check=True, env=env, cwd=tmp, capture_output=True, timeout=900)
    with h5py.File(out / "result.h5") as f:
        # the parameter file's header names the run folder: compare its values
        par = [ln for ln in (out / "best.par").read_text().splitlines() if not ln.startswith("#")]
        return {"par": par, "objective": f.attrs["objective"],
                **{k: f[k][()] for k in ("optimizer/best", "optimizer/median", "optimizer/sigma",
                                         "parameters/mean")}}


def test_a_stand_in_for_another_cpu_gives_the_same_optimization(tmp_path: Path) -> None:
    host = _optimize(tmp_path, "host", {})
    other = _optimize(tmp_path, "other", {
        "NUMBA_CPU_NAME": "generic", "NUMBA_CACHE_DIR": str(tmp_path / "numba_generic"),
        "OPENBLAS_CORETYPE": "Sandybridge", "GLIBC_TUNABLES": "glibc.cpu.hwcaps=-AVX2,-FMA"})
    assert other["par"] == host["par"]
    assert other["objective"] == host["objective"]
    for key in ("optimizer/best", "optimizer/median", "optimizer/sigma", "parameters/mean"):
        assert np.array_equal(other[key], host[key]), key


_MODEL_BYTES = """\
import hashlib, sys
import numpy as np
from kneeexo.control.reflex import leg_length
from kneeexo.model.spec import load_model
m = load_model(sys.argv[1])
h = hashlib.sha256()
for v in m.arrays:
    h.update(np.ascontiguousarray(v).tobytes())
h.update(np.float64(leg_length(m)).tobytes())
print(h.hexdigest())
"""


def test_the_model_is_built_to_the_same_bits_under_other_blas_kernels(tmp_path: Path) -> None:
    # the task is built in the calling process (Snakemake's, not pinned) and sent to the pinned
    # one: its arrays must not depend on the kernels OpenBLAS picked (Prescott's ddot rounded
    # a path length differently when np.linalg.norm computed it)
    model_file = str(Path(__file__).resolve().parents[1] / "config/model/ong2019.yaml")

    def build(env: dict[str, str]) -> str:
        return subprocess.run([sys.executable, "-c", _MODEL_BYTES, model_file], check=True,
                              env={**os.environ, **env}, capture_output=True, text=True,
                              timeout=300).stdout.strip()

    pinned = build(PINNED_ENV)
    for core in ("Prescott", "Sandybridge", "Haswell"):
        assert build({"OPENBLAS_CORETYPE": core, "OPENBLAS_NUM_THREADS": "2"}) == pinned, core
