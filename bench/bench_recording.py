"""Recording benchmark: simulate 10 s of the shipped normal gait (100 Hz), then time each
recording (median of repeats) and print the figures as JSON.

    python bench/bench_recording.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
from pathlib import Path

from kneeexo.cli import main as kneeexo
from kneeexo.recording import record_comparison, record_exo, record_scenario, verify_rrd


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        normal, exo = d / "normal.h5", d / "exo.h5"
        impaired = d / "bfsh_weakness_mild.h5"
        assert kneeexo(["simulate", "--scenario", "normal", "--out", str(normal)]) == 0
        assert kneeexo(["simulate", "--scenario", "bfsh_weakness_mild", "--params",
                        "config/params/normal_self.par", "--out", str(impaired)]) == 0
        assert kneeexo(["exo-track", str(normal), "--out", str(exo)]) == 0
        jobs = {
            "scenario_10s": lambda out: record_scenario(normal, out),
            "comparison": lambda out: record_comparison(
                normal, {"bfsh_weakness_mild": impaired}, out),
            "exo": lambda out: record_exo(exo, out),
        }
        report = {}
        for name, job in jobs.items():
            out = d / f"{name}.rrd"
            job(out)  # warm-up: numba kernels loaded from the cache
            runs = [job(out) for _ in range(args.repeats)]
            verify_rrd(out)
            report[name] = {
                "n_frames": runs[-1]["n_frames"], "entities": runs[-1]["entities"],
                "bytes": runs[-1]["bytes"],
                "write_s_median": statistics.median(r["write_s"] for r in runs),
                "total_s_median": statistics.median(r["total_s"] for r in runs),
            }
    print(json.dumps(report, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
