"""HDF5 result files: the project's record of every simulation, scenario and exoskeleton run.

Schema ``kneeexo.result``, version 1
====================================

Root attributes
---------------
``schema``          str   always ``"kneeexo.result"``
``schema_version``  int   ``1``; readers refuse other versions
``kind``            str   what produced the file, e.g. ``"simulation"``, ``"scenario"``, ``"exo"``
provenance          the fields of ``kneeexo.io.provenance.collect_provenance``:
                    ``kneeexo_version``, ``git_revision``, ``python_version``, ``platform``,
                    ``model_hash``, ``created_utc`` (str); ``seed`` (int); ``git_dirty``
                    (bool, or the str ``"unknown"``); ``config``, ``packages``, ``command``
                    (JSON strings; ``read_attrs`` decodes them). A provenance field whose
                    value is ``None`` is not written: absent means "not recorded".
other               writer-specific attributes passed as ``attrs`` (str, numbers, bools,
                    lists of these; dicts are stored as JSON strings). They must not reuse
                    the names above.

Groups
------
One HDF5 group per topic (e.g. ``/states``, ``/muscles``, ``/contact``); group names may be
paths (``"exo/tracking"``). A group may carry attributes of its own (``group_attrs`` of
``write_result``, same value types as the root's; ``read_group_attrs`` reads them back), e.g. the
metrics of the run it holds. Within a group:

* ``time`` (1-D, unit ``s``), when present, is the common time base of the group's series.
* 1-D datasets are one channel over time; 2-D datasets are time x channel.
* Every dataset carries ``unit`` (str, e.g. ``"rad"``, ``"N*m"``; ``"1"`` for dimensionless)
  and ``description`` (str); optionally ``sign_convention`` (str) and any other attributes.
* Every 2-D dataset carries ``columns``: one str per channel (``len == shape[1]``).
* Dtypes are numeric or bool. Arrays of more than 1000 elements are stored with gzip level 4
  and the shuffle filter.

Determinism
-----------
Same data + same provenance dict = byte-identical file: datasets are created with
``track_times=False`` (HDF5 would otherwise stamp creation times), groups, datasets and
attributes are written in sorted order, and the only timestamp is the ``created_utc`` field.
Files are written through ``kneeexo.io.atomic.atomic_path``: a file under its final name
is always complete.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import pandas as pd

from kneeexo.io.atomic import atomic_path

__all__ = [
    "COMPRESS_ABOVE",
    "JSON_ATTRS",
    "SCHEMA",
    "SCHEMA_VERSION",
    "ResultFileError",
    "open_result",
    "read_attrs",
    "read_group_attrs",
    "read_group_frame",
    "write_result",
]

SCHEMA = "kneeexo.result"
SCHEMA_VERSION = 1
COMPRESS_ABOVE = 1000  # elements; smaller arrays are not worth a chunked, filtered layout
JSON_ATTRS = ("config", "packages", "command")  # root attrs stored as JSON strings
_RESERVED = ("schema", "schema_version", "kind")

Datasets = Mapping[str, tuple[np.ndarray, Mapping[str, Any]]]


class ResultFileError(ValueError):
    """A file is not a readable kneeexo result (foreign, empty, truncated, not HDF5)."""


# --------------------------------------------------------------------------------------------
# writing


def _attr_value(value: Any, where: str) -> Any:
    """Map a Python value to something h5py stores portably (no pickles, no object arrays)."""
    if isinstance(value, str | bool | int | float | np.generic):
        return value
    if isinstance(value, Mapping):
        return json.dumps(value, sort_keys=True)
    if isinstance(value, list | tuple | np.ndarray):
        seq = list(value)
        if seq and all(isinstance(v, str) for v in seq):
            return np.array(seq, dtype=h5py.string_dtype("utf-8"))
        arr = np.asarray(seq)
        if arr.dtype.kind in "biuf":
            return arr
    raise TypeError(f"{where}: cannot store attribute value of type {type(value).__name__}")


def _set_attrs(obj: h5py.HLObject, attrs: Mapping[str, Any], where: str) -> None:
    for name in sorted(attrs):
        value = attrs[name]
        if value is None:
            continue
        obj.attrs[name] = _attr_value(value, f"{where} attribute {name!r}")


def _check_dataset(group: str, name: str, data: np.ndarray, attrs: Mapping[str, Any]) -> None:
    where = f"dataset {group}/{name}"
    for required in ("unit", "description"):
        if not isinstance(attrs.get(required), str) or not attrs[required]:
            raise ValueError(f"{where}: attribute {required!r} (non-empty str) is required")
    if data.dtype.kind not in "biuf":
        raise TypeError(f"{where}: dtype {data.dtype} is not numeric or bool")
    if data.ndim == 2:
        columns = attrs.get("columns")
        if (
            not isinstance(columns, list | tuple)
            or len(columns) != data.shape[1]
            or not all(isinstance(c, str) for c in columns)
        ):
            raise ValueError(
                f"{where}: a 2-D dataset needs attribute 'columns', a list of "
                f"{data.shape[1]} str (one per channel)"
            )


def write_result(
    path: str | os.PathLike[str],
    kind: str,
    groups: Mapping[str, Datasets],
    attrs: Mapping[str, Any],
    provenance: Mapping[str, Any],
    group_attrs: Mapping[str, Mapping[str, Any]] | None = None,
) -> None:
    """Write a result file atomically (see the module docstring for the schema).

    ``groups`` maps group name -> dataset name -> ``(array, attrs)``; every dataset's attrs
    need ``unit`` and ``description`` (2-D ones also ``columns``), else ``ValueError`` is
    raised before anything is written. ``provenance`` is normally ``collect_provenance(...)``.
    ``group_attrs`` (optional) maps a group name of ``groups`` to that group's attributes.
    """
    if not isinstance(kind, str) or not kind:
        raise ValueError("write_result: kind must be a non-empty str")
    given_twice = set(attrs) & set(provenance)
    reserved = (set(attrs) | set(provenance)) & set(_RESERVED)
    clash = sorted(given_twice | reserved)
    if clash:
        raise ValueError(f"write_result: attribute names {clash} are reserved or given twice")
    group_attrs = dict(group_attrs or {})
    unknown = sorted(set(group_attrs) - set(groups))
    if unknown:
        raise ValueError(f"write_result: group_attrs for groups not written: {unknown}")
    prepared: dict[str, dict[str, tuple[np.ndarray, Mapping[str, Any]]]] = {}
    for gname, datasets in groups.items():
        prepared[gname] = {}
        for dname, (data, dattrs) in datasets.items():
            arr = np.asarray(data)
            _check_dataset(gname, dname, arr, dattrs)
            prepared[gname][dname] = (arr, dattrs)

    root_attrs: dict[str, Any] = {"schema": SCHEMA, "schema_version": SCHEMA_VERSION, "kind": kind}
    root_attrs.update(_encode_provenance(provenance))
    root_attrs.update(attrs)

    with atomic_path(path) as tmp, h5py.File(tmp, "w") as fh:
        _set_attrs(fh, root_attrs, "root")
        for gname in sorted(prepared):
            grp = fh.require_group(gname)
            _set_attrs(grp, group_attrs.get(gname, {}), f"group {gname}")
            for dname in sorted(prepared[gname]):
                arr, dattrs = prepared[gname][dname]
                big = arr.size > COMPRESS_ABOVE
                ds = grp.create_dataset(
                    dname,
                    data=arr,
                    track_times=False,
                    compression="gzip" if big else None,
                    compression_opts=4 if big else None,
                    shuffle=big,
                )
                _set_attrs(ds, dattrs, f"dataset {gname}/{dname}")


def _encode_provenance(provenance: Mapping[str, Any]) -> dict[str, Any]:
    out = dict(provenance)
    for name in JSON_ATTRS:
        # collect_provenance already gives config as JSON; packages/command are containers.
        if name in out and out[name] is not None and not isinstance(out[name], str):
            out[name] = json.dumps(out[name], sort_keys=True)
    return out


# --------------------------------------------------------------------------------------------
# reading


def _as_str(value: Any) -> Any:
    return value.decode("utf-8") if isinstance(value, bytes) else value


def open_result(path: str | os.PathLike[str]) -> h5py.File:
    """Open a result file read-only after checking it is a kneeexo result of a known version.

    Raises ``FileNotFoundError`` if there is no such file and ``ResultFileError`` naming the
    file for anything that is not a complete result (text, empty, truncated, foreign HDF5).
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such result file")
    try:
        fh = h5py.File(path, "r")
    except OSError as exc:
        # h5py reports truncation, empty files and non-HDF5 files as bare OSErrors.
        size = path.stat().st_size
        what = "empty file" if size == 0 else f"not a readable HDF5 file ({size} bytes)"
        raise ResultFileError(f"{path}: {what}; expected a kneeexo result: {exc}") from exc
    try:
        schema = _as_str(fh.attrs.get("schema"))
        version = fh.attrs.get("schema_version")
        if schema != SCHEMA:
            found = "no 'schema' attribute" if schema is None else f"schema {schema!r}"
            raise ResultFileError(f"{path}: {found}; expected schema {SCHEMA!r} (foreign HDF5?)")
        if version is None or not np.issubdtype(type(version), np.integer):
            raise ResultFileError(f"{path}: missing or non-integer 'schema_version'")
        if int(version) != SCHEMA_VERSION:
            raise ResultFileError(
                f"{path}: schema_version {int(version)} is not supported "
                f"(this kneeexo reads {SCHEMA_VERSION})"
            )
        if not isinstance(_as_str(fh.attrs.get("kind")), str):
            raise ResultFileError(f"{path}: missing root attribute 'kind'")
    except BaseException:
        fh.close()
        raise
    return fh


def _decode_attr(value: Any) -> Any:
    value = _as_str(value)
    if isinstance(value, np.ndarray):
        return [_as_str(v) for v in value.tolist()]
    if isinstance(value, np.generic):
        return value.item()
    return value


def read_attrs(path: str | os.PathLike[str] | h5py.File) -> dict[str, Any]:
    """Root attributes as plain Python values; ``config``, ``packages`` and ``command`` are
    decoded from JSON."""
    if isinstance(path, h5py.File):
        return _read_attrs(path)
    with open_result(path) as fh:
        return _read_attrs(fh)


def _read_attrs(fh: h5py.File) -> dict[str, Any]:
    out = {name: _decode_attr(fh.attrs[name]) for name in sorted(fh.attrs)}
    for name in JSON_ATTRS:
        if isinstance(out.get(name), str):
            out[name] = json.loads(out[name])
    return out


def read_group_attrs(
    path_or_file: str | os.PathLike[str] | h5py.File, group: str
) -> dict[str, Any]:
    """The attributes of ``group`` as plain Python values (``{}`` if it has none)."""
    if isinstance(path_or_file, h5py.File):
        return _read_group_attrs(path_or_file, group)
    with open_result(path_or_file) as fh:
        return _read_group_attrs(fh, group)


def _read_group_attrs(fh: h5py.File, group: str) -> dict[str, Any]:
    grp = fh.get(group)
    if not isinstance(grp, h5py.Group):
        available = sorted(k for k in fh if isinstance(fh[k], h5py.Group))
        raise ResultFileError(f"{fh.filename}: no group {group!r}; groups: {available}")
    return {name: _decode_attr(grp.attrs[name]) for name in sorted(grp.attrs)}


def read_group_frame(path_or_file: str | os.PathLike[str] | h5py.File, group: str) -> pd.DataFrame:
    """The 1-D and 2-D series of ``group`` as a DataFrame.

    2-D datasets become columns ``<dataset>.<column>``. The index is the group's ``time``
    dataset (named ``time``) when present, else a RangeIndex. Datasets of other ranks are
    skipped. ``frame.attrs["units"]`` maps each column to its unit.
    """
    if isinstance(path_or_file, h5py.File):
        return _group_frame(path_or_file, group)
    with open_result(path_or_file) as fh:
        return _group_frame(fh, group)


def _group_frame(fh: h5py.File, group: str) -> pd.DataFrame:
    grp = fh.get(group)
    if not isinstance(grp, h5py.Group):
        available = sorted(k for k in fh if isinstance(fh[k], h5py.Group))
        raise ResultFileError(f"{fh.filename}: no group {group!r}; groups: {available}")
    columns: dict[str, np.ndarray] = {}
    units: dict[str, str] = {}
    lengths: dict[str, int] = {}
    for name in sorted(grp):
        ds = grp[name]
        if not isinstance(ds, h5py.Dataset) or name == "time" or ds.ndim not in (1, 2):
            continue
        data = ds[()]
        unit = _as_str(ds.attrs.get("unit", ""))
        lengths[name] = data.shape[0]
        if data.ndim == 1:
            columns[name] = data
            units[name] = unit
            continue
        names = [_as_str(c) for c in ds.attrs.get("columns", [])]
        if len(names) != data.shape[1]:
            raise ResultFileError(
                f"{fh.filename}: {group}/{name} has {data.shape[1]} channels but "
                f"{len(names)} 'columns' names"
            )
        for j, col in enumerate(names):
            columns[f"{name}.{col}"] = data[:, j]
            units[f"{name}.{col}"] = unit
    index = None
    if "time" in grp:
        index = pd.Index(grp["time"][()], name="time")
        lengths["time"] = len(index)
    if len(set(lengths.values())) > 1:
        raise ResultFileError(
            f"{fh.filename}: series in group {group!r} differ in length: {lengths}"
        )
    frame = pd.DataFrame(columns, index=index)
    frame.attrs["units"] = units
    return frame
