"""The recording of an exoskeleton tracking file: desired vs actual, per impedance set."""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import rerun as rr

from kneeexo.io import ResultFileError, open_result, read_attrs, read_group_attrs, read_group_frame
from kneeexo.recording.blueprint import exo_blueprint
from kneeexo.recording.rrd import _Stream, rrd_writer, time_column

__all__ = ["EXO_PANELS", "disturbance_window", "record_exo"]

JOINTS = ("knee", "hip")
# panel sub-path -> title; every set row shows these
EXO_PANELS = tuple([(f"{j}/angle", f"{j} angle, flexion + [deg]") for j in JOINTS]
                   + [(f"{j}/torque", f"{j} torque, flexion + [N*m]") for j in JOINTS]
                   + [("disturbance", "disturbance window [0/1]")])
# (file dataset, entity leaf, series name, colour) per joint
_ANGLES = (("angle_desired", "desired", (235, 235, 235)), ("angle", "actual", (230, 126, 34)))
_TORQUES = (("torque_desired", "desired", (235, 235, 235)),
            ("torque_commanded", "commanded", (230, 126, 34)),
            ("torque_disturbance", "disturbance", (231, 76, 60)))
_NEEDED = ["time", "gait_cycle_pct"] + [d for d, _, _ in _ANGLES + _TORQUES]


def disturbance_window(frame: pd.DataFrame, config: dict[str, Any] | None) -> np.ndarray:
    """(n,) 1.0 inside the disturbance window of each gait cycle, else 0.0.

    The window is the exo config's ``disturbance.window_pct`` of the gait cycle, else (config
    not recorded) wherever the disturbance torque is non-zero.
    """
    window = ((config or {}).get("disturbance") or {}).get("window_pct")
    if window is not None and len(window) == 2:
        pct = frame["gait_cycle_pct"].to_numpy(float)
        return ((pct >= float(window[0])) & (pct < float(window[1]))).astype(float)
    dist = frame[[c for c in frame.columns if c.startswith("torque_disturbance.")]]
    return (dist.to_numpy(float) != 0.0).any(axis=1).astype(float)


def _load(path: Path) -> tuple[dict[str, Any], list[tuple[dict[str, Any], pd.DataFrame]]]:
    with open_result(path) as fh:
        attrs = read_attrs(fh)
        if attrs.get("kind") != "exo":
            raise ResultFileError(f"{path}: a {attrs.get('kind')!r} result, expected an 'exo' "
                                  "result (kneeexo exo-track --out)")
        n = int(attrs.get("n_sets", 0))
        if attrs.get("tracked") is False:  # exo_track_step's file for a fallen gait
            return attrs, []
        if n < 1:
            raise ResultFileError(f"{path}: exo result without impedance sets (n_sets {n})")
        sets = []
        for i in range(n):
            group = f"set_{i}"
            if group not in fh:
                raise ResultFileError(f"{path}: exo result without group {group!r} "
                                      f"(n_sets is {n})")
            missing = [d for d in _NEEDED if d not in fh[group]]
            if missing:
                raise ResultFileError(f"{path}: {group} lacks datasets {missing}")
            sets.append((read_group_attrs(fh, group), read_group_frame(fh, group)))
    for i, (_, frame) in enumerate(sets):
        for d in _NEEDED[2:]:
            for j in JOINTS:
                if f"{d}.{j}" not in frame.columns:
                    raise ResultFileError(f"{path}: set_{i}/{d} lacks column {j!r}")
    return attrs, sets


def _series(stream: _Stream, entity: str, index: rr.TimeColumn, values: np.ndarray,
            name: str, color: tuple[int, int, int]) -> None:
    stream.static(entity, rr.SeriesLines(names=name, colors=[color], widths=[1.5]))
    stream.columns(entity, index, rr.Scalars.columns(scalars=np.asarray(values, float)))


def record_exo(exo_h5: str | os.PathLike[str], rrd_path: str | os.PathLike[str]
               ) -> dict[str, Any]:
    """Write the recording of an exo tracking file (``kneeexo exo-track --out``).

    Per impedance set ``i``: desired and actual knee and hip angles, desired, commanded and
    disturbance torques, and the disturbance window (0/1), on the timeline ``time`` [s] of
    the tracking run; the sets' metrics as a table. A file marking a gait as not tracked
    (``kneeexo.exo.pipeline.exo_track_step``) gives a recording with only that statement.
    """
    t0 = time.perf_counter()
    path = Path(exo_h5)
    attrs, sets = _load(path)
    config = attrs.get("config") if isinstance(attrs.get("config"), dict) else None
    titles = [f"set_{i}: B_d {m.get('B_d', float('nan')):g}, K_d {m.get('K_d', float('nan')):g}"
              for i, (m, _) in enumerate(sets)]
    blueprint = exo_blueprint([(f"/exo/set_{i}", t) for i, t in enumerate(titles)], EXO_PANELS)
    rows = ["| set | knee RMSE [deg] | knee max dev in disturbance [deg] | recovery [s] | "
            "knee torque RMSE [N*m] |", "|---|---|---|---|---|"]
    scenario = str(attrs.get("scenario", path.stem))
    with rrd_writer(rrd_path, blueprint, f"exo {scenario} ({path.name})",
                    {"source": str(path), "scenario": scenario,
                     "source_simulation": attrs.get("source_simulation")}) as (stream, stats):
        for i, (metrics, frame) in enumerate(sets):
            root = f"/exo/set_{i}"
            index = time_column(frame.index.to_numpy(float))
            for j in JOINTS:
                for dataset, leaf, color in _ANGLES:
                    _series(stream, f"{root}/{j}/angle/{leaf}", index,
                            frame[f"{dataset}.{j}"], leaf, color)
                for dataset, leaf, color in _TORQUES:
                    _series(stream, f"{root}/{j}/torque/{leaf}", index,
                            frame[f"{dataset}.{j}"], leaf, color)
            _series(stream, f"{root}/disturbance/window", index,
                    disturbance_window(frame, config), "in window", (231, 76, 60))

            def num(key: str, m: dict[str, Any] = metrics) -> str:
                v = m.get(key)
                return "-" if v is None else f"{float(v):.4g}"

            rows.append(f"| {titles[i]} | {num('knee_rmse_deg')} | "
                        f"{num('knee_max_dev_during_disturbance_deg')} | "
                        f"{num('recovery_time_s')} | {num('knee_torque_rmse_Nm')} |")
        if not sets:
            rows = [f"**{scenario}: not tracked.** {attrs.get('reason', '')}"]
        stream.static("/status", rr.TextDocument("\n".join(rows), media_type="text/markdown"))
    return stats.as_dict(n_sets=len(sets), n_frames=int(sum(len(f) for _, f in sets)),
                         total_s=round(time.perf_counter() - t0, 4))
