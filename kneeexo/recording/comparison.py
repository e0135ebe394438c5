"""The recording comparing the normal gait with impaired scenarios over the gait cycle."""

from __future__ import annotations

import os
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr

from kneeexo.analysis.gait import heel_strikes, strides
from kneeexo.data import STANDARD_GRAVITY
from kneeexo.io import read_attrs
from kneeexo.recording.blueprint import comparison_blueprint
from kneeexo.recording.inputs import SimulationData, load_simulation_data
from kneeexo.recording.rrd import _Stream, rrd_writer
from kneeexo.recording.scenario import CURVE_TITLES, status_text
from kneeexo.recording.walker import WalkerFrames, log_walker, walker_frames

__all__ = ["COMPARED_CURVES", "record_comparison", "scenario_label"]

COMPARED_CURVES = ("knee_flexion_deg", "knee_moment_Nm_per_kg")
CYCLE = np.arange(101)  # gait cycle [%], the summary's 101 points
NORMAL_COLOR = (235, 235, 235)
PALETTE = [(231, 76, 60), (52, 152, 219), (46, 204, 113), (241, 196, 15), (155, 89, 182),
           (230, 126, 34), (26, 188, 156)]


def scenario_label(h5_path: str | os.PathLike[str]) -> str:
    """The name a result file goes by in a comparison: its ``scenario`` attribute, else its
    file stem."""
    return str(read_attrs(h5_path).get("scenario") or Path(h5_path).stem)


def _stride(data: SimulationData, skip_s: float | None) -> tuple[float, float] | None:
    """The first steady right stride, found as ``gait_summary`` finds strides."""
    fy = data.grf[:, 0, 1]
    hs = heel_strikes(data.time, fy, body_weight_N=data.mass_kg * STANDARD_GRAVITY)
    bounds = strides(hs) if skip_s is None else strides(hs, skip_s=skip_s)
    return (float(bounds[0, 0]), float(bounds[0, 1])) if len(bounds) else None


def _resample(data: SimulationData, times: np.ndarray) -> dict[str, np.ndarray]:
    """Joint angles and activations interpolated at ``times``; contact and controller state,
    which jump, from the nearest sample."""
    def interp(a: np.ndarray) -> np.ndarray:
        return np.column_stack([np.interp(times, data.time, a[:, j]) for j in range(a.shape[1])])

    nearest = np.clip(np.searchsorted(data.time, times), 0, len(data.time) - 1)
    return {"q": interp(data.q), "activation": interp(data.activation),
            "grf": data.grf[nearest], "leg_state": data.leg_state[nearest]}


def _stride_frames(data: SimulationData, stride: tuple[float, float] | None, x_offset: float
                   ) -> tuple[rr.TimeColumn, WalkerFrames, dict[str, np.ndarray]]:
    """The walker over one stride (pelvis held at ``x_offset``, like a treadmill), or its last
    pose when it has no steady stride (it fell)."""
    if stride is None:
        times = data.time[-1:]
        index = rr.TimeColumn("gait_cycle_pct", sequence=CYCLE[:1])
    else:
        times = stride[0] + CYCLE / 100.0 * (stride[1] - stride[0])
        index = rr.TimeColumn("gait_cycle_pct", sequence=CYCLE)
    s = _resample(data, times)
    frames = walker_frames(data.model, s["q"]).shifted(x_offset - s["q"][:, 0])
    return index, frames, s


def _log_walker(stream: _Stream, root: str, data: SimulationData, index: rr.TimeColumn,
                frames: WalkerFrames, s: dict[str, np.ndarray], x_offset: float,
                label: str) -> None:
    log_walker(stream, root, index, frames, s["activation"], s["grf"], s["leg_state"],
               list(data.model.muscle_names))
    stream.static(f"{root}/ground", rr.LineStrips3D(
        [[[x_offset - 0.6, 0.0, 0.0], [x_offset + 0.6, 0.0, 0.0]]], colors=[(90, 90, 90)]))
    stream.static(f"{root}/label", rr.Points3D(
        [[x_offset, 2.0, 0.0]], labels=[label], radii=[0.001], show_labels=[True],
        colors=[(255, 60, 60)] if data.fell else [(235, 235, 235)]))


def record_comparison(
    normal_h5: str | os.PathLike[str],
    impaired: Mapping[str, str | os.PathLike[str]],
    rrd_path: str | os.PathLike[str],
    *,
    skip_s: float | None = None,
    spacing_m: float = 1.5,
) -> dict[str, Any]:
    """Write the comparison recording of the normal gait and each impaired scenario.

    Curves: the ``gait_summary`` mean knee flexion and knee moment (right leg) over the gait
    cycle, one series per scenario, overlaid, on the sequence timeline ``gait_cycle_pct``
    (0..100). Walkers: the first steady stride of each, side by side ``spacing_m`` apart.
    A scenario without a steady stride (fell) has no curves; its walker shows its last pose,
    labelled with the fall. ``skip_s`` is passed to ``gait_summary`` (default: its own).
    """
    from kneeexo.analysis.gait import gait_summary

    t0 = time.perf_counter()
    runs: dict[str, Path] = {"normal": Path(normal_h5)}
    for name, path in impaired.items():
        if name in runs:
            raise ValueError(f"record_comparison: scenario name {name!r} given twice")
        runs[name] = Path(path)
    kw = {} if skip_s is None else {"skip_s": skip_s}
    # everything is computed before the RRD stream opens, so write_s is the writing alone
    prepared = []
    for i, (name, path) in enumerate(runs.items()):
        data = load_simulation_data(path)
        summary = gait_summary(path, **kw)
        stride = _stride(data, skip_s)
        prepared.append((name, data, summary, stride,
                         *_stride_frames(data, stride, i * spacing_m)))
    curves = [(f"/curves/{key}", CURVE_TITLES[key]) for key in COMPARED_CURVES]
    blueprint = comparison_blueprint(curves, len(runs), spacing_m)
    rows = ["| scenario | status | steady strides | speed [m/s] |", "|---|---|---|---|"]
    fell = []
    with rrd_writer(rrd_path, blueprint, f"comparison of {', '.join(runs)}",
                    {"normal": str(runs["normal"])}) as (stream, stats):
        stream.static("/walkers", rr.ViewCoordinates.RIGHT_HAND_Y_UP)
        cycle = rr.TimeColumn("gait_cycle_pct", sequence=CYCLE)
        for i, (name, data, summary, stride, index, frames, s) in enumerate(prepared):
            part = rr.escape_entity_path_part(name)
            color = NORMAL_COLOR if i == 0 else PALETTE[(i - 1) % len(PALETTE)]
            status = status_text(data)
            if summary["fell"] or data.fell:
                fell.append(name)
            for key in COMPARED_CURVES:
                values = np.asarray(summary[key], float)
                if values.size != CYCLE.size:
                    continue  # no steady stride: no mean curve
                stream.static(f"/curves/{key}/{part}",
                              rr.SeriesLines(names=name, colors=[color], widths=[2.0]))
                stream.columns(f"/curves/{key}/{part}", cycle, rr.Scalars.columns(scalars=values))
            label = name if stride is not None else f"{name}: {status}"
            _log_walker(stream, f"/walkers/{part}", data, index, frames, s, i * spacing_m,
                        label)
            speed = summary.get("speed_m_per_s")
            rows.append(f"| {name} | {status} | {summary['strides']} | "
                        f"{'-' if speed is None else f'{speed:.3f}'} |")
        stream.static("/status", rr.TextDocument("\n".join(rows), media_type="text/markdown"))
    return stats.as_dict(scenarios=list(runs), fell=fell, n_frames=int(CYCLE.size),
                         total_s=round(time.perf_counter() - t0, 4))
