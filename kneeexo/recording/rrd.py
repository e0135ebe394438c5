"""RRD files: the atomic writer every recording goes through, ``rerun rrd verify``, read-back.

``rrd_writer`` streams a ``rerun.RecordingStream`` into a temporary file beside the target
(``kneeexo.io.atomic_path``) and renames it onto the target only after the stream is closed,
so an ``.rrd`` under its final name always has its footer (a killed writer leaves at most a
hidden ``.<name>.<pid>.<hex>.tmp``).

``verify_rrd`` runs the ``rerun`` binary of the installed rerun-sdk. It does not trust the exit
status alone: ``python -m rerun_cli`` drops the binary's status (always 0), and
``rerun rrd verify`` itself exits 0 on a file that is not an RRD at all ("0 files verified
without error."), so the count of verified files in its report is checked too.

``read_rrd`` reads a file back with rerun's own reader (``rerun.chunk.RrdReader``; 0.41 has no
``rerun.dataframe``, and the DataFusion query API needs the optional ``datafusion`` package):
one ``pyarrow.Table`` per entity of the recording, rows sorted by the ``time`` index.
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import subprocess
import time
import uuid
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import rerun as rr
import rerun.blueprint as rrb
from rerun.chunk import RrdReader

from kneeexo.io import atomic_path

__all__ = [
    "APPLICATION_ID",
    "RecordingError",
    "RrdStats",
    "blueprint_views",
    "read_rrd",
    "rerun_binary",
    "rrd_writer",
    "time_column",
    "verify_rrd",
]

APPLICATION_ID = "kneeexo"


def time_column(seconds: Any, timeline: str = "time") -> rr.TimeColumn:
    """A duration timeline of ``seconds``, rounded to the nearest nanosecond (rerun's float
    conversion truncates, which puts e.g. 0.983 ms of an RK4 grid one ns early)."""
    ns = np.rint(np.asarray(seconds, float) * 1e9).astype(np.int64)
    return rr.TimeColumn(timeline, duration=ns.astype("timedelta64[ns]"))


class RecordingError(RuntimeError):
    """An RRD file could not be written, verified or read back."""


@dataclass
class RrdStats:
    """What ``rrd_writer`` measured; filled in when the ``with`` block has ended."""

    path: Path
    entities: list[str] = field(default_factory=list)
    write_s: float = 0.0
    bytes: int = 0

    def as_dict(self, **extra: Any) -> dict[str, Any]:
        return {"rrd": str(self.path), "entities": len(self.entities), **extra,
                "write_s": round(self.write_s, 4), "bytes": self.bytes}


class _Stream:
    """A RecordingStream that remembers the entity paths it was given (for the report; a live
    stream, kneeexo.recording.live, has no file and no report: ``stats`` None)."""

    def __init__(self, rec: rr.RecordingStream, stats: RrdStats | None) -> None:
        self.rec = rec
        self._stats = stats

    def _seen(self, entity: str) -> None:
        if self._stats is not None and entity not in self._stats.entities:
            self._stats.entities.append(entity)

    def columns(self, entity: str, index: rr.TimeColumn | Sequence[rr.TimeColumn],
                columns: Any) -> None:
        """Rows of ``columns`` at ``index``: one timeline, or several of the same length."""
        self._seen(entity)
        indexes = [index] if isinstance(index, rr.TimeColumn) else list(index)
        self.rec.send_columns(entity, indexes=indexes, columns=columns, strict=True)

    def static(self, entity: str, archetype: Any) -> None:
        self._seen(entity)
        self.rec.log(entity, archetype, static=True, strict=True)


@contextlib.contextmanager
def rrd_writer(
    rrd_path: str | os.PathLike[str],
    blueprint: rrb.Blueprint,
    name: str,
    properties: dict[str, Any] | None = None,
) -> Iterator[tuple[_Stream, RrdStats]]:
    """Yield ``(stream, stats)``; the recording appears at ``rrd_path`` only if the body succeeds.

    The blueprint is saved in the file as the default blueprint (``rerun FILE.rrd`` opens it).
    ``properties`` (str / number values) are stored as recording properties ``kneeexo``.
    ``stats.write_s`` covers opening the stream to the rename (logging, flush, fsync).
    """
    target = Path(rrd_path)
    target.parent.mkdir(parents=True, exist_ok=True)
    stats = RrdStats(target)
    t0 = time.perf_counter()
    with atomic_path(target) as tmp:
        # A fresh recording id per file: rerun's default id is per process, which would merge
        # every recording written by one process when the files are opened together.
        rec = rr.RecordingStream(APPLICATION_ID, recording_id=uuid.uuid4())
        rec.save(tmp, default_blueprint=blueprint)
        try:
            rec.send_recording_name(name)
            if properties:
                rec.send_property("kneeexo", rr.AnyValues(**{
                    k: (v if isinstance(v, int | float) else str(v))
                    for k, v in properties.items() if v is not None}))
            yield _Stream(rec, stats), stats
            rec.flush()
        finally:
            # Dropping the file sink writes the RRD footer and closes the file; only then may
            # atomic_path fsync and rename it.
            rec.disconnect()
    stats.write_s = time.perf_counter() - t0
    stats.bytes = target.stat().st_size


def rerun_binary() -> str:
    """Path of the native ``rerun`` executable shipped with rerun-sdk (not the Python shim)."""
    try:
        import rerun_cli

        exe = Path(rerun_cli.__file__).with_name("rerun")
        if exe.is_file() and os.access(exe, os.X_OK):
            return str(exe)
    except ImportError:  # pragma: no cover - rerun-sdk always ships rerun_cli
        pass
    found = shutil.which("rerun")
    if found is None:
        raise RecordingError("the rerun command-line tool is not installed (rerun-sdk's rerun_cli)")
    return found


def verify_rrd(*paths: str | os.PathLike[str], timeout_s: float = 120.0) -> str:
    """Run ``rerun rrd verify`` on ``paths``; raise ``RecordingError`` unless all verify.

    Returns the tool's report. Checks the exit status and that the report counts every file
    as verified (the tool exits 0 on files that are not RRDs at all).
    """
    if not paths:
        raise ValueError("verify_rrd needs at least one file")
    cmd = [rerun_binary(), "rrd", "verify", *map(str, paths)]
    env = {**os.environ, "RERUN_ANALYTICS": "0"}
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s, env=env,
                          check=False)
    report = (proc.stdout + proc.stderr).strip()
    m = re.search(r"(\d+) files? verified without error", report)
    verified = int(m.group(1)) if m else 0
    if proc.returncode != 0 or verified != len(paths):
        names = ", ".join(map(str, paths))
        raise RecordingError(f"{names}: rerun rrd verify failed (exit status {proc.returncode}, "
                             f"{verified} of {len(paths)} verified): {' '.join(report.split())}")
    return report


def read_rrd(rrd_path: str | os.PathLike[str], *, static: bool = False) -> dict[str, pa.Table]:
    """The recording of an RRD file: entity path -> table of its chunks.

    Temporal data (the default) is sorted by the ``time`` index; ``static=True`` gives the
    static data instead. Columns are rerun's ``Archetype:component`` names.
    """
    path = Path(rrd_path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such RRD file")
    try:
        chunks = list(RrdReader(path).stream())
    except Exception as exc:  # the reader raises plain ValueError/OSError variants
        raise RecordingError(f"{path}: not a readable RRD file: {exc}") from exc
    batches: dict[str, list[pa.RecordBatch]] = {}
    for chunk in chunks:
        if chunk.is_static == static:
            batches.setdefault(chunk.entity_path, []).append(chunk.to_record_batch())
    out = {}
    for entity, parts in batches.items():
        table = pa.concat_tables([pa.Table.from_batches([b]) for b in parts],
                                 promote_options="permissive")
        if "time" in table.column_names:
            table = table.sort_by("time")
        out[entity] = table
    return out


def blueprint_views(rrd_path: str | os.PathLike[str]) -> list[tuple[str, str]]:
    """``(view class, origin)`` of every view of the blueprint stored in an RRD file, e.g.
    ``("3D", "/walker")``; empty if the file has no blueprint."""
    reader = RrdReader(Path(rrd_path))
    views = []
    for store in reader.blueprints():
        for chunk in reader.stream(store=store):
            batch = chunk.to_record_batch()
            if "ViewBlueprint:class_identifier" not in batch.schema.names:
                continue
            kinds = batch.column("ViewBlueprint:class_identifier").to_pylist()
            origins = batch.column("ViewBlueprint:space_origin").to_pylist()
            views += [(k[0], o[0]) for k, o in zip(kinds, origins, strict=True) if k and o]
    return sorted(views)
