"""OpenSim files of a kneeexo simulation result: the model, the motion and Storage tables.

``export_opensim(result.h5, out_dir)`` writes, for a result file of the ``kneeexo.sim.output``
layout (a simulation, or the published gait of an optimization or scenario):

``<stem>.osim``                  the source OpenSim model of the kneeexo model (package data,
                                 ``kneeexo/data/opensim/``) with the result's muscle changes
                                 (root attribute ``muscle_changes``) applied: each changed
                                 muscle's ``max_isometric_force`` / ``optimal_fiber_length``
                                 times its factor, as ``Model.with_muscle_changes`` scales them
                                 (the pennation angle at optimal length is a property of its own
                                 and stays, so the fiber width scales with the length, as in
                                 kneeexo). Plain XML editing: the ``opensim`` package is not
                                 needed.
``<stem>.mot``                   the motion: every coordinate of the source model, by its
                                 OpenSim name, rotations in degrees (``inDegrees=yes``),
                                 translations in m; coordinates kneeexo does not have (the
                                 locked ``lumbar_extension``) at their default value. Opens in
                                 the OpenSim GUI with ``<stem>.osim`` or with the source model.
``<stem>_states.sto``            the OpenSim state vector over time (rad, m, rad/s, m/s,
                                 activation, fiber length [m]), columns named by the OpenSim 4
                                 state paths (``/jointset/hip_r/hip_flexion_r/value``,
                                 ``/forceset/gastroc_r/activation``) so that
                                 ``StatesTrajectory.createFromStatesTable`` makes model states of
                                 it for OpenSim's analyses.
``<stem>_muscles.sto``           excitation, activation, fiber length [m], fiber velocity [m/s,
                                 positive lengthening] and tendon force [N] of each muscle,
                                 columns named ``/forceset/<muscle>|<output>``: OpenSim 4's name
                                 of a component's output channel (what ``TableReporter`` and
                                 ``opensim-cmd analyze`` write), the output names being those of
                                 OpenSim's ``Muscle``. Bare 3.3-style muscle names would not tell
                                 five quantities of one muscle apart in one table.
``<stem>_muscle_moments.sto``    generalized forces of all muscles and of the passive joint
``<stem>_ligament_moments.sto``  limits (``CoordinateLimitForce``), columns named as OpenSim's
                                 inverse dynamics writes them (``hip_flexion_r_moment`` [N*m],
                                 ``pelvis_tx_force`` [N]): inverse dynamics of the motion with
                                 the limit forces applied (its default) estimates the first.
``<stem>_grf.sto``               the ground reaction force on each foot in the layout of
                                 OpenSim's external loads (``ground_force_r_vx`` .. ``_pz``,
                                 ``ground_torque_r_x`` ..): force [N] at kneeexo's centre of
                                 pressure on the ground plane y = 0 (the vertical-force weighted
                                 x of the contact points; 0 when the foot is unloaded). kneeexo
                                 records no free moment, so the torques are 0; the point's z is
                                 0, which only moves out-of-plane moments, carried by the planar
                                 joints.

Rows are the result's recorded samples, times as recorded; numbers are written with 17
significant digits, so OpenSim reads the result's doubles back unchanged. The Storage header
(``version=1``, ``nRows``, ``nColumns``, ``inDegrees``, ``endheader``) is the one OpenSim 3 and 4
both read (``Storage``, ``TimeSeriesTable``). Every file is written atomically.
"""

from __future__ import annotations

import json
import math
import os
import re
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from importlib.resources import files
from pathlib import Path
from typing import Any
from xml.sax.saxutils import escape

import h5py
import numpy as np

from kneeexo.io.atomic import write_text_atomic
from kneeexo.io.hdf5 import open_result, read_attrs

__all__ = [
    "FILE_SUFFIXES",
    "MUSCLE_OUTPUTS",
    "OpenSimExportError",
    "OsimCoordinate",
    "OsimDocument",
    "SOURCE_MODELS",
    "export_opensim",
    "read_osim",
    "scale_muscles",
    "source_model_file",
    "storage_text",
    "write_storage",
]

# kneeexo model name (root attribute ``model_name`` of a result) -> its source OpenSim model in
# kneeexo/data/opensim/ (the file the model file transcribes; see its PROVENANCE.md)
SOURCE_MODELS = {"ong2019": "gait9dof18musc_Thelen_20170320.osim"}

# what export_opensim writes: name -> suffix after the stem (the workflow names its outputs so)
FILE_SUFFIXES = {
    "model": ".osim",
    "motion": ".mot",
    "states": "_states.sto",
    "muscles": "_muscles.sto",
    "muscle_moments": "_muscle_moments.sto",
    "ligament_moments": "_ligament_moments.sto",
    "grf": "_grf.sto",
}

# kneeexo muscle dataset -> (OpenSim Muscle output name, the unit both use)
MUSCLE_OUTPUTS = {
    "excitation": ("excitation", "1"),
    "activation": ("activation", "1"),
    "fiber_length": ("fiber_length", "m"),
    "fiber_velocity": ("fiber_velocity", "m/s"),
    "tendon_force": ("tendon_force", "N"),
}
# the muscle parameters a scenario changes (kneeexo.scenarios) = the .osim property names
SCALED_PROPERTIES = ("max_isometric_force", "optimal_fiber_length")
_ROTATION_UNIT = "rad"
_TRANSLATION_UNIT = "m"


class OpenSimExportError(ValueError):
    """A result or model that cannot be exported; the message names the file and the key."""


@dataclass(frozen=True)
class OsimCoordinate:
    """One coordinate of an OpenSim model file."""

    name: str
    joint: str          # the joint that owns it (its OpenSim 4 path: /jointset/<joint>/<name>)
    rotational: bool    # motion_type rotational (value in rad) or translational (m)
    default: float      # default_value [rad or m]
    locked: bool

    @property
    def state_path(self) -> str:
        return f"/jointset/{self.joint}/{self.name}"


# --------------------------------------------------------------------------------------------
# the model file


def source_model_file(model_name: str) -> Path:
    """The packaged source .osim of a kneeexo model (``SOURCE_MODELS``)."""
    if model_name not in SOURCE_MODELS:
        raise OpenSimExportError(
            f"model {model_name!r}: no source OpenSim model is known for it; accepted: "
            f"{', '.join(SOURCE_MODELS)} (or give the .osim to export with)")
    return Path(str(files("kneeexo.data").joinpath("opensim", SOURCE_MODELS[model_name])))


class OsimDocument:
    """An .osim file: its text, and a parse of it to read the model's structure.

    OpenSim 3 names some elements ``Class::Member`` (``HuntCrossleyForce::ContactParameters``),
    which is not a name an XML parser accepts; the parse reads a copy with those renamed, and
    edits go to the original text, which otherwise stays byte for byte (line endings, comments,
    the formatting of every number not changed).
    """

    def __init__(self, text: str, where: str) -> None:
        self.text = text
        self.where = where
        try:
            root = ET.fromstring(_TAG_SCOPE.sub(r"\1__", text))
        except ET.ParseError as exc:
            raise OpenSimExportError(f"{where}: not a readable OpenSim model (XML: {exc})") \
                from None
        if root.tag != "OpenSimDocument" or root.find("Model") is None:
            raise OpenSimExportError(f"{where}: not an OpenSim model file (expected "
                                     "<OpenSimDocument><Model>)")
        self.root = root

    @property
    def model_name(self) -> str:
        return self.root.find("Model").get("name", "")

    def coordinates(self) -> list[OsimCoordinate]:
        """Every coordinate of the model in file order, with the joint owning it.

        OpenSim 3 files nest ``CoordinateSet/objects/Coordinate`` in each joint, OpenSim 4
        files ``coordinates/Coordinate``; both are read.
        """
        out = []
        for joint in self.root.iter():
            coords = joint.findall("./CoordinateSet/objects/Coordinate") + joint.findall(
                "./coordinates/Coordinate")
            for c in coords:
                name = c.get("name", "")
                motion = c.findtext("motion_type", "rotational").strip()
                if motion not in ("rotational", "translational"):
                    raise OpenSimExportError(f"{self.where}: Coordinate {name!r}: motion_type "
                                             f"{motion!r}; accepted: rotational, translational")
                out.append(OsimCoordinate(
                    name=name, joint=joint.get("name", ""), rotational=motion == "rotational",
                    default=float(c.findtext("default_value", "0")),
                    locked=c.findtext("locked", "false").strip() == "true"))
        return out

    def muscles(self) -> dict[str, dict[str, float]]:
        """{muscle: {property: value}} of the forces that have every ``SCALED_PROPERTIES``
        (the model's muscles), in file order."""
        forces = self.root.find("Model/ForceSet/objects")
        out = {}
        for f in forces if forces is not None else ():
            values = [f.findtext(p) for p in SCALED_PROPERTIES]
            if all(v is not None for v in values):
                out[f.get("name", "")] = {p: float(v)
                                          for p, v in zip(SCALED_PROPERTIES, values, strict=True)}
        return out

    def _element_span(self, name: str) -> tuple[int, int]:
        """Start and end offsets in the text of the ForceSet element called ``name``."""
        forces = self.root.find("Model/ForceSet/objects")
        tag = next(f.tag for f in forces if f.get("name") == name).replace("__", "::")
        starts = [m for m in re.finditer(rf'<{re.escape(tag)}\s+name="{re.escape(name)}"\s*>',
                                         self.text)]
        if len(starts) != 1:
            raise OpenSimExportError(f"{self.where}: {len(starts)} elements <{tag} "
                                     f'name="{name}">; expected one')
        end = self.text.find(f"</{tag}>", starts[0].end())
        return starts[0].end(), end

    def set_property(self, muscle: str, prop: str, value: float) -> None:
        """Replace the value of ``<prop>`` in the muscle's element (17 significant digits)."""
        lo, hi = self._element_span(muscle)
        block = self.text[lo:hi]
        found = list(re.finditer(rf"(<{prop}>)([^<]*)(</{prop}>)", block))
        if len(found) != 1:
            raise OpenSimExportError(f"{self.where}: muscle {muscle!r} has {len(found)} "
                                     f"<{prop}> elements; expected one")
        m = found[0]
        block = block[:m.start(2)] + f"{value:.17g}" + block[m.end(2):]
        self.text = self.text[:lo] + block + self.text[hi:]

    def rename_model(self, name: str, note: str) -> None:
        """Set the model's name and put ``note`` as an XML comment on the line after
        ``<Model>``, with the file's own line ending and indentation."""
        m = re.search(r'(<Model\s+name=")([^"]*)("\s*>)(\r?\n)([ \t]*)', self.text)
        if m is None:
            raise OpenSimExportError(f'{self.where}: no <Model name="..."> line')
        safe = note.replace("--", "- -")  # "--" may not occur inside a comment
        head = f"{m.group(1)}{escape(name, {chr(34): '&quot;'})}{m.group(3)}{m.group(4)}"
        comment = f"{m.group(5)}<!-- {safe} -->{m.group(4)}{m.group(5)}"
        self.text = self.text[:m.start()] + head + comment + self.text[m.end():]


# an element name with an OpenSim 3 class scope (`<HuntCrossleyForce::ContactParameters`)
_TAG_SCOPE = re.compile(r"(</?[A-Za-z_][\w.-]*)::")


def read_osim(path: str | os.PathLike[str]) -> OsimDocument:
    """Read an .osim file (``OsimDocument``); errors name the file."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise FileNotFoundError(f"{path}: OpenSim model file not found") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise OpenSimExportError(f"{path}: not UTF-8 text ({exc})") from None
    return OsimDocument(text, str(path))


def _factor(value: Any, where: str) -> float:
    ok = isinstance(value, int | float) and not isinstance(value, bool)
    if not (ok and math.isfinite(value) and value > 0.0):
        raise OpenSimExportError(f"{where}: factor {value!r} is not a positive number")
    return float(value)


def scale_muscles(doc: OsimDocument, changes: Mapping[str, Mapping[str, Any]],
                  where: str = "muscle_changes") -> list[tuple[str, str, float, float]]:
    """Scale muscle properties of ``doc``: ``{muscle: {property: factor}}`` as in
    ``Model.with_muscle_changes``. Returns ``(muscle, property, old, new)`` per change.

    The new value is written with 17 significant digits: the double OpenSim reads back is the
    product of the file's value and the factor, as kneeexo computes it.
    """
    muscles = doc.muscles()
    done = []
    for muscle in sorted(changes):
        if muscle not in muscles:
            raise OpenSimExportError(f"{where}.{muscle}: no such muscle in the OpenSim model; "
                                     f"accepted: {', '.join(muscles)}")
        params = changes[muscle]
        if not isinstance(params, Mapping):
            raise OpenSimExportError(f"{where}.{muscle}: expected a mapping of "
                                     f"{' / '.join(SCALED_PROPERTIES)} to factors")
        for prop in sorted(params):
            if prop not in SCALED_PROPERTIES:
                raise OpenSimExportError(f"{where}.{muscle}.{prop}: unknown muscle parameter; "
                                         f"accepted: {', '.join(SCALED_PROPERTIES)}")
            factor = _factor(params[prop], f"{where}.{muscle}.{prop}")
            old = muscles[muscle][prop]
            new = old * factor
            doc.set_property(muscle, prop, new)
            done.append((muscle, prop, old, new))
    return done


# --------------------------------------------------------------------------------------------
# Storage files


def storage_text(name: str, time: np.ndarray, columns: Mapping[str, np.ndarray],
                 in_degrees: bool) -> str:
    """An OpenSim Storage file (.sto / .mot) as text: header, a ``time`` column, then
    ``columns`` in their order. Refuses non-finite values and times that do not increase
    (OpenSim cannot use either)."""
    time = np.asarray(time, float)
    data = [time] + [np.asarray(v, float) for v in columns.values()]
    labels = ["time", *columns]
    for label, col in zip(labels, data, strict=True):
        if col.shape != time.shape:
            raise ValueError(f"{name}: column {label!r} has {col.shape} values, time "
                             f"{time.shape}")
        if not np.isfinite(col).all():
            raise OpenSimExportError(f"{name}: column {label!r} has non-finite values")
    if np.any(np.diff(time) <= 0):
        raise OpenSimExportError(f"{name}: times are not increasing")
    lines = [name, "version=1", f"nRows={time.size}", f"nColumns={len(labels)}",
             f"inDegrees={'yes' if in_degrees else 'no'}", "endheader", "\t".join(labels)]
    table = np.stack(data, axis=1)
    lines += ["\t".join(f"{v:.17g}" for v in row) for row in table.tolist()]
    return "\n".join(lines) + "\n"


def write_storage(path: str | os.PathLike[str], name: str, time: np.ndarray,
                  columns: Mapping[str, np.ndarray], in_degrees: bool) -> None:
    """Write ``storage_text(name, time, columns, in_degrees)`` to ``path`` atomically."""
    write_text_atomic(path, storage_text(name, time, columns, in_degrees))


# --------------------------------------------------------------------------------------------
# the result file


@dataclass
class _Series:
    data: np.ndarray       # (n, channels)
    columns: list[str]
    units: list[str]       # per channel


def _as_str(v: Any) -> str:
    return v.decode("utf-8") if isinstance(v, bytes) else str(v)


def _series(fh: h5py.File, key: str) -> _Series:
    ds = fh.get(key)
    if not isinstance(ds, h5py.Dataset) or ds.ndim != 2:
        raise OpenSimExportError(f"{fh.filename}: no 2-D dataset {key!r}; expected a kneeexo "
                                 "simulation result (kneeexo.sim.output)")
    columns = [_as_str(c) for c in ds.attrs["columns"]]
    per_column = ds.attrs.get("column_units")
    units = ([_as_str(u) for u in per_column] if per_column is not None
             else [_as_str(ds.attrs["unit"])] * len(columns))
    return _Series(np.asarray(ds[()], float), columns, units)


def _time(fh: h5py.File, group: str, reference: np.ndarray | None) -> np.ndarray:
    ds = fh.get(f"{group}/time")
    if not isinstance(ds, h5py.Dataset):
        raise OpenSimExportError(f"{fh.filename}: no dataset '{group}/time'; expected a kneeexo "
                                 "simulation result (kneeexo.sim.output)")
    time = np.asarray(ds[()], float)
    if reference is not None and not np.array_equal(time, reference):
        raise OpenSimExportError(f"{fh.filename}: {group}/time differs from coordinates/time")
    return time


def _require_unit(series: _Series, expected: str, key: str, file: str) -> None:
    bad = sorted({u for u in series.units if u != expected})
    if bad:
        raise OpenSimExportError(f"{file}: {key}: unit {bad[0]!r}; accepted: {expected!r}")


def _changes(attrs: Mapping[str, Any], file: str) -> dict[str, dict[str, Any]]:
    raw = attrs.get("muscle_changes", "{}")
    try:
        changes = json.loads(raw) if isinstance(raw, str) else raw
    except json.JSONDecodeError as exc:
        raise OpenSimExportError(f"{file}: root attribute muscle_changes is not JSON: {exc}") \
            from None
    if not isinstance(changes, dict):
        raise OpenSimExportError(f"{file}: root attribute muscle_changes: expected a mapping "
                                 "{muscle: {parameter: factor}}")
    return changes


def _stem_paths(out_dir: Path, stem: str) -> dict[str, Path]:
    return {key: out_dir / f"{stem}{suffix}" for key, suffix in FILE_SUFFIXES.items()}


def export_opensim(result: str | os.PathLike[str], out_dir: str | os.PathLike[str],
                   source: str | os.PathLike[str] | None = None,
                   stem: str | None = None) -> dict[str, Path]:
    """Write the OpenSim files of a simulation result (see the module docstring) into
    ``out_dir`` as ``<stem><suffix>`` (``FILE_SUFFIXES``; stem: the result file's).

    ``source`` is the OpenSim model to start from (default: the packaged source model of the
    result's ``model_name``); its coordinates and muscles must be the result's, else
    ``OpenSimExportError`` names what differs. Everything is checked before the first file is
    written. Returns {file kind: path}.
    """
    result = Path(result)
    where = str(result)
    with open_result(result) as fh:
        attrs = read_attrs(fh)
        q = _series(fh, "coordinates/q")
        qd = _series(fh, "coordinates/qd")
        time = _time(fh, "coordinates", None)
        muscles = {key: _series(fh, f"muscles/{key}") for key in MUSCLE_OUTPUTS}
        _time(fh, "muscles", time)
        moments = {key: _series(fh, f"moments/{key}") for key in ("tau_muscle", "tau_ligament")}
        _time(fh, "moments", time)
        grf = {key: _series(fh, f"grf/{key}") for key in ("fx", "fy", "cop_x")}
        _time(fh, "grf", time)

    source_path = (Path(source) if source is not None
                   else source_model_file(str(attrs.get("model_name", ""))))
    doc = read_osim(source_path)
    coords = doc.coordinates()
    _check_model(q, muscles["activation"].columns, coords, list(doc.muscles()),
                 where, source_path)
    stem = stem or result.stem
    label = str(attrs.get("scenario", stem))

    changed = scale_muscles(doc, _changes(attrs, where), f"{where}: muscle_changes")
    what = "; ".join(f"{m} {p} {old:.6g} -> {new:.6g}" for m, p, old, new in changed) or \
        "no muscle changes"
    doc.rename_model(label, f"Written by kneeexo from {result.name} (scenario {label}): the "
                     f"model {source_path.name} ({doc.model_name}) with {what}.")
    texts = {"model": doc.text}

    motion, states = _coordinate_columns(q, qd, coords, time)
    names = muscles["activation"].columns
    for key in ("activation", "fiber_length"):
        for j, m in enumerate(names):
            states[f"/forceset/{m}/{key}"] = muscles[key].data[:, j]
    texts["motion"] = storage_text(f"{label} coordinates (kneeexo)", time, motion, True)
    texts["states"] = storage_text(f"{label} states (kneeexo)", time, states, False)
    texts["muscles"] = storage_text(f"{label} muscles (kneeexo)", time,
                                    _muscle_columns(muscles, where), False)
    for key, part in (("muscle_moments", "tau_muscle"), ("ligament_moments", "tau_ligament")):
        texts[key] = storage_text(f"{label} {key.replace('_', ' ')} (kneeexo)", time,
                                  _moment_columns(moments[part], q.columns, part, where), False)
    texts["grf"] = storage_text(f"{label} ground reaction forces (kneeexo)", time,
                                _grf_columns(grf, where), False)

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = _stem_paths(out_dir, stem)
    for key, text in texts.items():
        write_text_atomic(paths[key], text)
    return paths


def _coordinate_columns(q: _Series, qd: _Series, coords: Sequence[OsimCoordinate],
                        time: np.ndarray) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """The motion's columns (degrees for rotations) and the states' coordinate columns, for
    every coordinate of the OpenSim model in its order."""
    index = {name: j for j, name in enumerate(q.columns)}
    motion, states = {}, {}
    for c in coords:
        if c.name in index:
            value, speed = q.data[:, index[c.name]], qd.data[:, index[c.name]]
        else:  # a locked coordinate kneeexo welds (checked in _check_model)
            value, speed = np.full(time.shape, c.default), np.zeros(time.shape)
        motion[c.name] = np.degrees(value) if c.rotational else value
        states[f"{c.state_path}/value"] = value
        states[f"{c.state_path}/speed"] = speed
    return motion, states


def _muscle_columns(muscles: Mapping[str, _Series], file: str) -> dict[str, np.ndarray]:
    names = muscles["activation"].columns
    out = {}
    for key, (output, unit) in MUSCLE_OUTPUTS.items():
        _require_unit(muscles[key], unit, f"muscles/{key}", file)
        if muscles[key].columns != names:
            raise OpenSimExportError(f"{file}: muscles/{key}: columns differ from "
                                     "muscles/activation")
        for j, m in enumerate(names):
            out[f"/forceset/{m}|{output}"] = muscles[key].data[:, j]
    return out


def _moment_columns(tau: _Series, coordinates: list[str], part: str,
                    file: str) -> dict[str, np.ndarray]:
    """Inverse dynamics' names: <coordinate>_moment [N*m], <coordinate>_force [N]."""
    if tau.columns != coordinates:
        raise OpenSimExportError(f"{file}: moments/{part}: columns differ from coordinates/q")
    out = {}
    for j, (c, unit) in enumerate(zip(tau.columns, tau.units, strict=True)):
        if unit not in ("N*m", "N"):
            raise OpenSimExportError(f"{file}: moments/{part}: unit {unit!r} of {c}; "
                                     "accepted: 'N*m', 'N'")
        out[f"{c}_{'moment' if unit == 'N*m' else 'force'}"] = tau.data[:, j]
    return out


def _grf_columns(grf: Mapping[str, _Series], file: str) -> dict[str, np.ndarray]:
    for key, unit in (("fx", "N"), ("fy", "N"), ("cop_x", "m")):
        _require_unit(grf[key], unit, f"grf/{key}", file)
    legs = grf["fx"].columns
    zero = np.zeros(grf["fx"].data.shape[0])
    cols: dict[str, np.ndarray] = {}
    for j, leg in enumerate(legs):
        for axis, value in (("vx", grf["fx"].data[:, j]), ("vy", grf["fy"].data[:, j]),
                            ("vz", zero), ("px", grf["cop_x"].data[:, j]), ("py", zero),
                            ("pz", zero)):
            cols[f"ground_force_{leg}_{axis}"] = value
    for leg in legs:
        for axis in "xyz":
            cols[f"ground_torque_{leg}_{axis}"] = zero
    return cols


def _check_model(q: _Series, muscles: Sequence[str], coords: Sequence[OsimCoordinate],
                 osim_muscles: Sequence[str], file: str, source: Path) -> None:
    """The result and the OpenSim model must describe the same body: every coordinate of the
    result is one of the model's, of the same kind (rad: rotational, m: translational); the
    model's other coordinates are locked (kneeexo welds them); the muscles are the same."""
    by_name = {c.name: c for c in coords}
    for name, unit in zip(q.columns, q.units, strict=True):
        if name not in by_name:
            raise OpenSimExportError(f"{file}: coordinate {name!r} is not in {source}; "
                                     f"its coordinates: {', '.join(by_name)}")
        rotational = by_name[name].rotational
        expected = _ROTATION_UNIT if rotational else _TRANSLATION_UNIT
        if unit != expected:
            kind = "rotational" if rotational else "translational"
            raise OpenSimExportError(f"{file}: coordinates/q column {name!r} in {unit!r}, but it "
                                     f"is {kind} in {source}; accepted unit: {expected!r}")
    free = [c.name for c in coords if c.name not in q.columns and not c.locked]
    if free:
        raise OpenSimExportError(f"{file}: {source} has unlocked coordinates the result does not "
                                 f"have: {', '.join(free)}")
    if sorted(muscles) != sorted(osim_muscles):
        missing = sorted(set(osim_muscles) - set(muscles))
        extra = sorted(set(muscles) - set(osim_muscles))
        raise OpenSimExportError(f"{file}: the muscles differ from {source}'s (not in the "
                                 f"result: {missing or 'none'}; not in the model: "
                                 f"{extra or 'none'})")
