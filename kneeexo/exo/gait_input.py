"""The desired gait of a tracking run from a simulated gait (a kind "simulation" HDF5 file).

The exoskeleton follows the mean steady-stride curves of the simulated leg
(``kneeexo.analysis.gait.gait_summary``, right leg): hip and knee flexion [deg] and the internal
hip and knee moments, extension positive, per kg x the model's ``total_mass_kg`` (root attribute
of the file) -> N m; one cycle lasts the mean steady-stride duration. Only a gait that walked the
whole simulation and has at least one steady stride is accepted: a fallen gait's last strides
are not a gait to train.
"""

from __future__ import annotations

import os
from typing import Any

from kneeexo.analysis.gait import DEFAULT_SKIP_S, gait_summary, load_simulation
from kneeexo.exo.desired import DesiredGait
from kneeexo.io import ResultFileError

__all__ = ["ExoInputError", "UntrackableGaitError", "desired_from_simulation",
           "load_simulation_gait"]

# Root attributes of the source simulation copied into the tracking file as source_<name>.
SOURCE_ATTRS = ("git_revision", "git_dirty", "model_hash", "created_utc", "scenario",
                "params_file", "status_name", "simulated_s")


class ExoInputError(ValueError):
    """The gait given to the exoskeleton is unusable (not a simulation, fell, no strides)."""


class UntrackableGaitError(ExoInputError):
    """A valid simulation whose gait is not one to train: it fell, or has no steady stride."""


def load_simulation_gait(path: str | os.PathLike[str]) -> tuple[DesiredGait, dict[str, Any]]:
    """(desired gait, source description) of a simulation file.

    The description holds what the tracking file records of its source: ``file``,
    ``total_mass_kg``, ``strides``, ``stride_duration_s``, ``speed_m_per_s``, ``walked_s`` and
    the source's provenance (``SOURCE_ATTRS``, where present). Raises ``ExoInputError`` naming the
    file if it is not a simulation result, if the gait fell, or if it has no steady stride;
    ``FileNotFoundError`` if there is no such file.
    """
    try:
        frames, attrs = load_simulation(path)
    except ResultFileError as exc:
        raise ExoInputError(f"{exc}; exo tracking needs a walking simulation") from None
    if "total_mass_kg" not in attrs:
        raise ExoInputError(f"{path}: simulation without root attribute 'total_mass_kg'")
    summary = gait_summary(frames, attrs=attrs)
    walked = summary["walked_s"]
    if summary["strides"] == 0:
        why = f"fell after {walked:.2f} s" if summary["fell"] else (
            f"walked {walked:.2f} s; strides count from {DEFAULT_SKIP_S:g} s on: simulate longer")
        raise UntrackableGaitError(f"no steady strides in {path} ({why})")
    if summary["fell"]:
        raise UntrackableGaitError(
            f"{path}: the gait fell after {walked:.2f} s ({summary['strides']} steady strides "
            "before); exo tracking needs a gait that walks the whole simulation")
    mass = float(attrs["total_mass_kg"])
    desired = DesiredGait.from_summary(summary, mass)
    info: dict[str, Any] = {
        "file": str(path),
        "total_mass_kg": mass,
        "strides": int(summary["strides"]),
        "stride_duration_s": float(summary["stride_duration_s"]),
        "speed_m_per_s": summary["speed_m_per_s"],
        "walked_s": float(walked),
    }
    info.update({k: attrs[k] for k in SOURCE_ATTRS if k in attrs and k not in info})
    return desired, info


def desired_from_simulation(path: str | os.PathLike[str]) -> DesiredGait:
    """The desired gait (mean steady stride) of a simulation file; see ``load_simulation_gait``."""
    return load_simulation_gait(path)[0]
