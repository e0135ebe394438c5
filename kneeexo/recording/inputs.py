"""The inputs of the recordings: a simulation result file, checked, with its model.

Every missing piece is a ``ResultFileError`` that names the file and what is missing, so the
``kneeexo`` command reports it as a one-line user error.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from kneeexo.io import ResultFileError, read_attrs
from kneeexo.model.spec import Model, ModelError, default_model_path, load_model
from kneeexo.sim.output import read_simulation

__all__ = ["LEGS", "SimulationData", "load_simulation_data"]

LEGS = ("r", "l")
# group -> datasets the recordings draw (each a 2-D dataset with the named columns)
_NEEDED = {
    "coordinates": ("q",),
    "moments": ("net",),
    "muscles": ("activation",),
    "grf": ("fx", "fy", "cop_x"),
    "gait": ("leg_state",),
}


@dataclass
class SimulationData:
    """The series of one simulation file, columns in the model's order."""

    path: Path
    attrs: dict[str, Any]
    model: Model
    time: np.ndarray          # (n,) [s]
    q: np.ndarray             # (n, nq) [rad; m for pelvis_tx, pelvis_ty]
    net: np.ndarray           # (n, nq) net joint moments [N*m]
    activation: np.ndarray    # (n, nmus) [1]
    grf: np.ndarray           # (n, 2 legs, [fx, fy, cop_x]) [N, N, m]
    leg_state: np.ndarray     # (n, 2 legs) gait-state codes, -1 unknown

    @property
    def name(self) -> str:
        """The scenario name of the file, else its stem."""
        return str(self.attrs.get("scenario") or self.path.stem)

    @property
    def mass_kg(self) -> float:
        return float(self.attrs["total_mass_kg"])

    @property
    def fell(self) -> bool:
        return str(self.attrs.get("status_name", "completed")) != "completed"

    @property
    def end_s(self) -> float:
        """Time of the last sample (the fall, for a fallen run)."""
        return float(self.attrs.get("simulated_s", self.time[-1]))


def _matrix(path: Path, frames: dict[str, pd.DataFrame], group: str, dataset: str,
            columns: list[str]) -> np.ndarray:
    frame = frames[group]
    wanted = [f"{dataset}.{c}" for c in columns]
    missing = [w for w in wanted if w not in frame.columns]
    if missing:
        raise ResultFileError(f"{path}: {group}/{dataset} lacks columns "
                              f"{[m.split('.', 1)[1] for m in missing]}")
    return frame[wanted].to_numpy(dtype=float)


def _model(path: Path, attrs: dict[str, Any]) -> Model:
    """The model the file was simulated with: its ``model_file``, else the shipped model."""
    candidates = []
    if attrs.get("model_file"):
        candidates.append(Path(str(attrs["model_file"])))
    candidates.append(default_model_path())  # model_file is relative to the run's directory
    for candidate in candidates:
        if not candidate.is_file():
            continue
        try:
            model = load_model(candidate)
        except ModelError:
            continue
        if (list(model.coordinate_names) == list(attrs.get("coordinate_names", []))
                and list(model.muscle_names) == list(attrs.get("muscle_names", []))):
            return model
    tried = ", ".join(str(c) for c in candidates)
    raise ResultFileError(f"{path}: no model file with the file's coordinate_names and "
                          f"muscle_names (tried {tried})")


def load_simulation_data(h5_path: str | os.PathLike[str]) -> SimulationData:
    """Read and check a simulation result file (``kind="simulation"``) for recording."""
    path = Path(h5_path)
    frames = read_simulation(path)  # FileNotFoundError / ResultFileError naming the file
    attrs = read_attrs(path)
    for key in ("coordinate_names", "muscle_names", "total_mass_kg"):
        if key not in attrs:
            raise ResultFileError(f"{path}: simulation result without root attribute {key!r}")
    for group, datasets in _NEEDED.items():
        if group not in frames:
            raise ResultFileError(f"{path}: simulation result without group {group!r} "
                                  f"(needs {', '.join(f'{group}/{d}' for d in datasets)})")
    model = _model(path, attrs)
    coords, muscles = list(model.coordinate_names), list(model.muscle_names)
    time = frames["coordinates"].index.to_numpy(dtype=float)
    if time.size == 0:
        raise ResultFileError(f"{path}: simulation result without samples")
    for group in _NEEDED:
        other = frames[group].index.to_numpy(dtype=float)
        if other.shape != time.shape or not np.array_equal(other, time):
            raise ResultFileError(f"{path}: group {group!r} has another time base than "
                                  "'coordinates'")
    legs = list(LEGS)
    grf = np.stack([_matrix(path, frames, "grf", d, legs) for d in ("fx", "fy", "cop_x")],
                   axis=-1)
    return SimulationData(
        path=path,
        attrs=attrs,
        model=model,
        time=time,
        q=_matrix(path, frames, "coordinates", "q", coords),
        net=_matrix(path, frames, "moments", "net", coords),
        activation=_matrix(path, frames, "muscles", "activation", muscles),
        grf=grf,
        leg_state=_matrix(path, frames, "gait", "leg_state", legs).astype(np.int64),
    )
