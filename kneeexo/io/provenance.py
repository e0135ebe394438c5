"""Provenance of a result: which code, environment, configuration and model produced it.

``collect_provenance`` never fails because of the environment: a missing git, a checkout
without commits, or an uninstalled package all become ``"unknown"`` or are left out.
``hash_model`` gives a resolved model (nested dicts/lists/NumPy arrays) a stable identity.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import importlib.metadata as _md
import json
import platform
import subprocess
import sys
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["PACKAGES", "canonical_json", "collect_provenance", "hash_model"]

# Distribution names (as pip knows them) whose versions are recorded when installed.
PACKAGES: tuple[str, ...] = (
    "numpy",
    "scipy",
    "numba",
    "cma",
    "h5py",
    "pandas",
    "snakemake",
    "rerun-sdk",
    "mujoco",
)

UNKNOWN = "unknown"

_PACKAGE_DIR = Path(__file__).resolve().parent.parent  # .../kneeexo


def _kneeexo_version() -> str:
    try:
        return _md.version("kneeexo")
    except _md.PackageNotFoundError:
        pass
    # Running from a source tree that is not installed: read the version it declares.
    pyproject = _PACKAGE_DIR.parent / "pyproject.toml"
    try:
        with open(pyproject, "rb") as fh:
            return str(tomllib.load(fh)["project"]["version"])
    except (OSError, KeyError, tomllib.TOMLDecodeError):
        return UNKNOWN


def _git(*args: str) -> str | None:
    try:
        out = subprocess.run(
            ["git", "-C", str(_PACKAGE_DIR), *args],
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip()


def _git_state() -> tuple[str, bool | str]:
    """(revision, dirty) of the checkout holding this package, or ("unknown", "unknown")."""
    toplevel = _git("rev-parse", "--show-toplevel")
    # An installed copy inside some unrelated repository (e.g. a venv in another checkout)
    # must not report that repository's revision.
    if not toplevel or Path(toplevel).resolve() / "kneeexo" != _PACKAGE_DIR:
        return UNKNOWN, UNKNOWN
    revision = _git("rev-parse", "HEAD")
    if not revision:  # e.g. a fresh repository without commits
        return UNKNOWN, UNKNOWN
    status = _git("status", "--porcelain", "--untracked-files=no")
    dirty: bool | str = UNKNOWN if status is None else bool(status)
    return revision, dirty


def _package_versions() -> dict[str, str]:
    versions = {}
    for name in PACKAGES:
        try:
            versions[name] = _md.version(name)
        except _md.PackageNotFoundError:
            continue
    return versions


def collect_provenance(
    config: dict | None,
    seed: int | None,
    model_hash: str | None,
    command: list[str] | None = None,
) -> dict[str, Any]:
    """Describe the code, environment and inputs of a run.

    Returns a flat dict of strings, numbers and plain containers, ready for
    ``kneeexo.io.hdf5.write_result``: ``kneeexo_version``, ``git_revision``, ``git_dirty``
    (bool, or "unknown"), ``python_version``, ``platform``, ``packages`` (name -> version),
    ``config`` (JSON string with sorted keys), ``seed``, ``model_hash``, ``command`` (defaults
    to ``sys.argv``) and ``created_utc`` (ISO 8601, seconds).
    """
    revision, dirty = _git_state()
    return {
        "kneeexo_version": _kneeexo_version(),
        "git_revision": revision,
        "git_dirty": dirty,
        "python_version": platform.python_version(),
        "platform": platform.platform(),
        "packages": _package_versions(),
        "config": json.dumps(config, sort_keys=True, default=_json_default),
        "seed": None if seed is None else int(seed),
        "model_hash": model_hash,
        "command": list(sys.argv) if command is None else [str(c) for c in command],
        "created_utc": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
    }


def _json_default(obj: Any) -> Any:
    # Configs may carry NumPy scalars or paths after resolution.
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"cannot record {type(obj).__name__} in the config provenance")


def _plain(obj: Any, where: str) -> Any:
    """Convert a model structure to plain JSON types; reject what has no canonical form."""
    if isinstance(obj, dict):
        out = {}
        for key, value in obj.items():
            if not isinstance(key, str):
                # int/str keys would collide after JSON conversion ({1: a} vs {"1": a}).
                raise TypeError(f"hash_model: key {key!r} at {where or '<root>'} is not a string")
            out[key] = _plain(value, f"{where}.{key}" if where else key)
        return out
    if isinstance(obj, list | tuple):
        return [_plain(v, f"{where}[{i}]") for i, v in enumerate(obj)]
    if isinstance(obj, np.ndarray):
        if obj.dtype.kind not in "biuf":
            raise TypeError(f"hash_model: array at {where} has unsupported dtype {obj.dtype}")
        return obj.tolist()  # same values as a list -> same hash
    if isinstance(obj, np.generic):
        return _plain(obj.item(), where)
    if obj is None or isinstance(obj, bool | int | str):
        return obj
    if isinstance(obj, float):
        return obj
    raise TypeError(f"hash_model: value at {where or '<root>'} has unsupported type {type(obj)}")


def canonical_json(obj: Any) -> str:
    """Canonical JSON of a nested dict/list/NumPy structure: sorted keys, no whitespace,
    floats written with ``repr`` (shortest round-trip form, so every bit counts)."""
    # json writes floats with float.__repr__; allow_nan keeps NaN/Infinity distinguishable.
    return json.dumps(
        _plain(obj, ""), sort_keys=True, separators=(",", ":"), ensure_ascii=True, allow_nan=True
    )


def hash_model(obj: Any) -> str:
    """SHA-256 (hex) of ``canonical_json(obj)``: equal for equal resolved models whatever the
    dict key order; NumPy arrays hash like the equivalent nested lists; 1 and 1.0 differ."""
    return hashlib.sha256(canonical_json(obj).encode("ascii")).hexdigest()
