"""Benchmark: 19 desired gaits x 3 impedance sets of a 10-cycle tracking run; prints JSON.

The 19 impairment scenarios' simulated gaits come from the simulator later; until then the five
Schwartz 2008 speed groups (each with its own stride time) are cycled through 19 slots, which
exercises the same code path with real, differently shaped gait curves.

    PYTHONPATH=. python bench/bench_exo.py [config/exo.yaml]
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from kneeexo.data import SPEED_GROUPS, normative_gait, normative_stride_time_s
from kneeexo.exo import DesiredGait, track_default_sets
from kneeexo.exo.config import load_exo_config

N_SCENARIOS = 19


def main(argv: list[str]) -> None:
    cfg_path = Path(argv[0]) if argv else Path(__file__).resolve().parents[1] / "config/exo.yaml"
    cfg = load_exo_config(cfg_path)
    gaits = [
        DesiredGait.from_normative(
            normative_gait(g), cfg.tracking.body_mass_kg, normative_stride_time_s(g)
        )
        for g in SPEED_GROUPS
    ]
    t0 = time.perf_counter()
    track_default_sets(gaits[0], cfg)  # JIT compile or cache load, timed separately
    warmup_s = time.perf_counter() - t0

    t0 = time.perf_counter()
    rows = [track_default_sets(gaits[i % len(gaits)], cfg) for i in range(N_SCENARIOS)]
    total_s = time.perf_counter() - t0
    n_runs = sum(len(r) for r in rows)
    steps = sum(m["steps_per_cycle"] * m["n_cycles"] for r in rows for m in r)
    print(json.dumps({
        "benchmark": "exo_tracking",
        "config": str(cfg_path),
        "n_scenarios": N_SCENARIOS,
        "n_impedance_sets": len(cfg.impedance_sets),
        "n_runs": n_runs,
        "n_cycles_per_run": cfg.tracking.n_cycles,
        "rk4_steps_total": steps,
        "warmup_s": round(warmup_s, 3),
        "total_s": round(total_s, 3),
        "per_run_ms": round(1e3 * total_s / n_runs, 2),
        "per_step_us": round(1e6 * total_s / steps, 3),
        "under_60_s": total_s < 60.0,
    }, indent=2))


if __name__ == "__main__":
    main(sys.argv[1:])
