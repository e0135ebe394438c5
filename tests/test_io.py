"""Tests of kneeexo.io: atomic output, provenance, and the HDF5 result schema."""

from __future__ import annotations

import datetime as dt
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import h5py
import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from kneeexo.io import (
    ResultFileError,
    atomic_path,
    collect_provenance,
    hash_model,
    open_result,
    read_attrs,
    read_group_frame,
    write_bytes_atomic,
    write_result,
    write_text_atomic,
)
from kneeexo.io import provenance as prov_mod
from kneeexo.io.atomic import remove_temporaries

REPO = Path(__file__).resolve().parents[1]


def _temps(directory: Path) -> list[Path]:
    return sorted(directory.glob(".*.tmp"))


def _groups(n: int = 2000) -> dict:
    t = np.arange(n) / 100.0
    q = np.column_stack([np.sin(t), np.cos(t), t])
    return {
        "states": {
            "time": (t, {"unit": "s", "description": "simulation time"}),
            "q": (
                q,
                {
                    "unit": "rad",
                    "description": "joint angles",
                    "columns": ["hip", "knee", "ankle"],
                    "sign_convention": "flexion positive",
                },
            ),
            "contact": (t > 1.0, {"unit": "1", "description": "foot on ground"}),
        },
        "exo/tracking": {
            "step": (np.arange(10, dtype=np.int32), {"unit": "1", "description": "index"}),
        },
    }


@pytest.fixture(scope="module")
def provenance() -> dict:
    return collect_provenance({"simulation": {"step_hz": 2400}, "seed": 7}, 7, "abc123", ["x"])


# --------------------------------------------------------------------------------------------
# atomic writes


def test_text_and_bytes_are_written_and_replace_existing(tmp_path: Path) -> None:
    target = tmp_path / "out.txt"
    write_text_atomic(target, "one\n")
    write_text_atomic(target, "two\n")
    assert target.read_text() == "two\n"
    write_bytes_atomic(target, b"\x00\x01")
    assert target.read_bytes() == b"\x00\x01"
    assert _temps(tmp_path) == []


def test_exception_mid_write_leaves_target_untouched(tmp_path: Path) -> None:
    target = tmp_path / "out.txt"
    target.write_text("old")
    with pytest.raises(RuntimeError, match="boom"), atomic_path(target) as tmp:
        assert tmp.parent == tmp_path and tmp.name.startswith(".out.txt.")
        tmp.write_text("half of the ne")
        raise RuntimeError("boom")
    assert target.read_text() == "old"
    assert _temps(tmp_path) == []


def test_exception_mid_write_result_leaves_no_file(tmp_path: Path, provenance: dict) -> None:
    target = tmp_path / "r.h5"
    groups = _groups()
    # An unstorable attribute value fails only while the file is being written.
    groups["states"]["q"][1]["bad"] = object()
    with pytest.raises(TypeError, match="bad"):
        write_result(target, "simulation", groups, {}, provenance)
    assert not target.exists()
    assert _temps(tmp_path) == []


def test_body_that_writes_nothing_is_an_error(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError), atomic_path(tmp_path / "x"):
        pass
    assert not (tmp_path / "x").exists()


def _spawn(code: str) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=str(REPO))
    return subprocess.Popen(
        [sys.executable, "-c", textwrap.dedent(code)],
        stdout=subprocess.PIPE,
        text=True,
        env=env,
    )


def _killed_inside_atomic_write(target: Path, size: int) -> subprocess.Popen:
    """A process SIGKILLed while it writes size bytes to target through atomic_path."""
    proc = _spawn(
        f"""
        import time
        from kneeexo.io.atomic import atomic_path
        with atomic_path({str(target)!r}) as tmp, open(tmp, "wb") as fh:
            fh.write(b"x" * {size})
            fh.flush()
            print("writing", flush=True)
            time.sleep(60)
        """
    )
    try:
        assert proc.stdout.readline().strip() == "writing"
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        proc.kill()
    return proc


def test_sigkill_inside_atomic_write_leaves_no_target(tmp_path: Path) -> None:
    target = tmp_path / "big.bin"
    proc = _killed_inside_atomic_write(target, 1_000_000)
    assert proc.returncode == -signal.SIGKILL
    assert not target.exists()
    left = _temps(tmp_path)
    assert len(left) == 1  # the kill did hit mid-write: only the temp file exists
    # the next job in the folder removes it, and nothing else
    keep = tmp_path / "keep.tmp"
    keep.write_bytes(b"not hidden: not a temporary of kneeexo.io.atomic")
    assert remove_temporaries(tmp_path) == left
    assert _temps(tmp_path) == [] and keep.exists()


def test_the_next_write_of_a_target_removes_its_killed_writers_temporaries_only(
        tmp_path: Path) -> None:
    """A job killed inside the final write of its output, in a folder it shares with other
    jobs (results/starts/<scenario>/): its rerun's write of that output removes what the
    killed writer left, and nothing of a live writer or of another output."""
    target = tmp_path / "start1.h5"
    proc = _killed_inside_atomic_write(target, 1000)
    killed = _temps(tmp_path)
    assert len(killed) == 1 and killed[0].name.startswith(f".start1.h5.{proc.pid}.")
    # a live writer of the same name (this process's parent stands in for it), the killed
    # writer's temporary of a name sharing the prefix, and of another output
    live = tmp_path / f".start1.h5.{os.getppid()}.0badcafe.tmp"
    other_name = tmp_path / f".start1.h5.bak.{proc.pid}.0badcafe.tmp"
    other_output = tmp_path / f".start2.h5.{proc.pid}.0badcafe.tmp"
    for path in (live, other_name, other_output):
        path.write_bytes(b"")
    write_bytes_atomic(target, b"complete")
    assert target.read_bytes() == b"complete"
    assert _temps(tmp_path) == sorted([live, other_name, other_output])


def test_sigkill_during_repeated_write_result_never_exposes_partial_file(tmp_path: Path) -> None:
    target = tmp_path / "r.h5"
    code = f"""
        import numpy as np
        from kneeexo.io.hdf5 import write_result
        print("started", flush=True)
        k = 0
        while True:
            k += 1
            data = np.full(300_000, float(k))
            groups = {{"g": {{"x": (data, {{"unit": "1", "description": "k"}})}}}}
            write_result({str(target)!r}, "test", groups, {{"iteration": k}}, {{}})
        """
    rng = random.Random(1)
    for _ in range(3):
        target.unlink(missing_ok=True)
        proc = _spawn(code)
        try:
            assert proc.stdout.readline().strip() == "started"
            time.sleep(rng.uniform(0.0, 0.4))
            proc.send_signal(signal.SIGKILL)
            proc.wait(timeout=10)
        finally:
            proc.kill()
        if target.exists():
            with open_result(target) as fh:
                k = int(fh.attrs["iteration"])
                assert np.array_equal(fh["g/x"][()], np.full(300_000, float(k)))


# --------------------------------------------------------------------------------------------
# writing and reading results


def test_round_trip_arrays_and_attrs(tmp_path: Path, provenance: dict) -> None:
    path = tmp_path / "r.h5"
    groups = _groups()
    write_result(path, "simulation", groups, {"scenario": "normal", "speed_mps": 1.2}, provenance)

    with open_result(path) as fh:
        for gname, datasets in groups.items():
            for dname, (data, attrs) in datasets.items():
                ds = fh[gname][dname]
                assert ds.dtype == data.dtype
                assert np.array_equal(ds[()], data)
                assert ds.attrs["unit"] == attrs["unit"]
                assert ds.attrs["description"] == attrs["description"]
        q = fh["states/q"]
        assert list(q.attrs["columns"]) == ["hip", "knee", "ankle"]
        assert q.attrs["sign_convention"] == "flexion positive"
        # Large arrays are compressed, small ones are not.
        assert (q.compression, q.compression_opts, q.shuffle) == ("gzip", 4, True)
        assert fh["exo/tracking/step"].compression is None

    attrs = read_attrs(path)
    assert attrs["schema"] == "kneeexo.result" and attrs["schema_version"] == 1
    assert attrs["kind"] == "simulation"
    assert attrs["scenario"] == "normal" and attrs["speed_mps"] == 1.2
    assert attrs["seed"] == 7 and isinstance(attrs["seed"], int)
    assert attrs["config"] == {"seed": 7, "simulation": {"step_hz": 2400}}
    assert attrs["packages"]["numpy"] == np.__version__
    assert attrs["command"] == ["x"]
    assert attrs["model_hash"] == "abc123"
    assert attrs["created_utc"] == provenance["created_utc"]


def test_read_group_frame_expands_columns_and_indexes_by_time(
    tmp_path: Path, provenance: dict
) -> None:
    path = tmp_path / "r.h5"
    groups = _groups(50)
    write_result(path, "simulation", groups, {}, provenance)
    frame = read_group_frame(path, "states")
    t, q = groups["states"]["time"][0], groups["states"]["q"][0]
    assert list(frame.columns) == ["contact", "q.hip", "q.knee", "q.ankle"]
    assert frame.index.name == "time"
    np.testing.assert_array_equal(frame.index.to_numpy(), t)
    np.testing.assert_array_equal(frame["q.knee"].to_numpy(), q[:, 1])
    assert frame.attrs["units"]["q.ankle"] == "rad"
    # Without a time dataset: a RangeIndex; an open file is accepted too.
    with open_result(path) as fh:
        other = read_group_frame(fh, "exo/tracking")
    assert isinstance(other.index, pd.RangeIndex) and list(other.columns) == ["step"]
    with pytest.raises(ResultFileError, match="no group 'nope'"):
        read_group_frame(path, "nope")


def test_read_group_frame_refuses_series_of_different_lengths(
    tmp_path: Path, provenance: dict
) -> None:
    path = tmp_path / "r.h5"
    a = {"unit": "1", "description": "d"}
    write_result(path, "x", {"g": {"a": (np.zeros(3), a), "b": (np.zeros(4), a)}}, {}, provenance)
    with pytest.raises(ResultFileError, match="differ in length"):
        read_group_frame(path, "g")


@pytest.mark.parametrize("missing", ["unit", "description"])
def test_unit_and_description_are_required(tmp_path: Path, provenance: dict, missing: str) -> None:
    groups = _groups()
    del groups["states"]["q"][1][missing]
    with pytest.raises(ValueError, match=f"states/q.*'{missing}'"):
        write_result(tmp_path / "r.h5", "simulation", groups, {}, provenance)
    assert not (tmp_path / "r.h5").exists()


def test_2d_datasets_need_one_column_name_per_channel(tmp_path: Path, provenance: dict) -> None:
    groups = _groups()
    groups["states"]["q"][1]["columns"] = ["hip", "knee"]
    with pytest.raises(ValueError, match="columns"):
        write_result(tmp_path / "r.h5", "simulation", groups, {}, provenance)


def test_reserved_attribute_names_are_refused(tmp_path: Path, provenance: dict) -> None:
    for attrs in ({"schema": "mine"}, {"seed": 3}):
        with pytest.raises(ValueError, match="reserved or given twice"):
            write_result(tmp_path / "r.h5", "simulation", _groups(), attrs, provenance)


def test_same_data_and_provenance_give_identical_bytes(tmp_path: Path, provenance: dict) -> None:
    a, b = tmp_path / "a.h5", tmp_path / "b.h5"
    groups = _groups()
    write_result(a, "simulation", groups, {"x": 1, "y": "z"}, provenance)
    time.sleep(1.1)  # HDF5 object timestamps have 1 s resolution
    # Same content given in a different insertion order.
    reordered = {g: dict(reversed(list(ds.items()))) for g, ds in reversed(list(groups.items()))}
    write_result(b, "simulation", reordered, {"y": "z", "x": 1}, dict(reversed(provenance.items())))
    assert a.read_bytes() == b.read_bytes()


# --------------------------------------------------------------------------------------------
# files that are not results


def _valid_file(path: Path, provenance: dict) -> Path:
    rng = np.random.default_rng(0)  # incompressible data so the file is large
    data = {"x": (rng.random(200_000), {"unit": "1", "description": "noise"})}
    write_result(path, "simulation", {"g": data}, {}, provenance)
    return path


def test_foreign_hdf5_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "foreign.h5"
    with h5py.File(path, "w") as fh:
        fh["x"] = np.arange(3)
    with pytest.raises(ResultFileError, match=r"foreign\.h5.*schema"):
        open_result(path)


def test_wrong_schema_version_is_refused(tmp_path: Path, provenance: dict) -> None:
    path = _valid_file(tmp_path / "v.h5", provenance)
    with h5py.File(path, "r+") as fh:
        fh.attrs["schema_version"] = 2
    with pytest.raises(ResultFileError, match=r"v\.h5: schema_version 2"):
        open_result(path)


def test_empty_file_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "empty.h5"
    path.touch()
    with pytest.raises(ResultFileError, match=r"empty\.h5: empty file"):
        open_result(path)


def test_truncated_file_is_refused(tmp_path: Path, provenance: dict) -> None:
    whole = _valid_file(tmp_path / "whole.h5", provenance).read_bytes()
    path = tmp_path / "truncated.h5"
    path.write_bytes(whole[: len(whole) // 2])
    with pytest.raises(ResultFileError, match=r"truncated\.h5: not a readable HDF5"):
        open_result(path)
    with pytest.raises(ResultFileError, match=r"truncated\.h5"):
        read_attrs(path)


def test_text_file_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "notes.h5"
    path.write_text("time,q\n0,1\n")
    with pytest.raises(ResultFileError, match=r"notes\.h5: not a readable HDF5"):
        read_group_frame(path, "states")


def test_missing_file_is_named(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match=r"absent\.h5"):
        open_result(tmp_path / "absent.h5")


# --------------------------------------------------------------------------------------------
# provenance


def test_collect_provenance_fields(provenance: dict) -> None:
    assert set(provenance) == {
        "kneeexo_version",
        "git_revision",
        "git_dirty",
        "python_version",
        "platform",
        "packages",
        "config",
        "seed",
        "model_hash",
        "command",
        "created_utc",
    }
    assert provenance["config"] == '{"seed": 7, "simulation": {"step_hz": 2400}}'
    assert provenance["packages"]["h5py"] == h5py.__version__
    assert provenance["python_version"] == ".".join(map(str, sys.version_info[:3]))
    created = dt.datetime.fromisoformat(provenance["created_utc"])
    assert created.utcoffset() == dt.timedelta(0)
    assert collect_provenance(None, None, None)["command"] == sys.argv


def test_provenance_without_git_is_unknown(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("PATH", "")  # no git executable
    prov = collect_provenance(None, None, None)
    assert prov["git_revision"] == "unknown" and prov["git_dirty"] == "unknown"


@pytest.mark.skipif(shutil.which("git") is None, reason="git not installed")
def test_provenance_reads_revision_and_dirty_flag(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    pkg = tmp_path / "kneeexo"
    pkg.mkdir()
    (pkg / "a.py").write_text("x = 1\n")

    def git(*args: str) -> str:
        cmd = ["git", "-c", "user.name=t", "-c", "user.email=t@t", "-C", str(tmp_path), *args]
        return subprocess.run(cmd, check=True, capture_output=True, text=True).stdout.strip()

    git("init", "-q")
    monkeypatch.setattr(prov_mod, "_PACKAGE_DIR", pkg.resolve())
    assert prov_mod._git_state() == ("unknown", "unknown")  # no commit yet
    git("add", ".")
    git("commit", "-q", "-m", "init")
    head = git("rev-parse", "HEAD")
    assert prov_mod._git_state() == (head, False)
    (pkg / "a.py").write_text("x = 2\n")
    assert prov_mod._git_state() == (head, True)
    # A package directory that is not <toplevel>/kneeexo is not this checkout.
    monkeypatch.setattr(prov_mod, "_PACKAGE_DIR", tmp_path.resolve())
    assert prov_mod._git_state() == ("unknown", "unknown")


# --------------------------------------------------------------------------------------------
# hash_model


def test_hash_model_ignores_key_order_and_sees_tiny_changes() -> None:
    model = {"muscles": {"HAMS": {"f_max": 2594.0, "l_opt": 0.0976}}, "g": -9.81, "n": 18}
    same = {"n": 18, "g": -9.81, "muscles": {"HAMS": {"l_opt": 0.0976, "f_max": 2594.0}}}
    assert hash_model(model) == hash_model(same)
    nudged = {"n": 18, "g": -9.81, "muscles": {"HAMS": {"l_opt": 0.0976 + 1e-12, "f_max": 2594.0}}}
    assert hash_model(model) != hash_model(nudged)
    assert len(hash_model(model)) == 64


def test_hash_model_numpy_matches_lists_and_types_matter() -> None:
    arr = {"x": np.array([[1.5, 2.0], [3.0, 4.25]]), "k": np.int64(3), "f": np.float64(0.1)}
    lst = {"x": [[1.5, 2.0], [3.0, 4.25]], "k": 3, "f": 0.1}
    assert hash_model(arr) == hash_model(lst)
    assert hash_model({"a": 1}) != hash_model({"a": 1.0})
    with pytest.raises(TypeError, match="not a string"):
        hash_model({1: "a"})
    with pytest.raises(TypeError, match="unsupported type"):
        hash_model({"a": object()})


_values = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False) | st.text(max_size=5),
    lambda children: (
        st.lists(children, max_size=4) | st.dictionaries(st.text(max_size=5), children, max_size=5)
    ),
    max_leaves=25,
)


def _shuffled(obj: object, rnd: random.Random) -> object:
    if isinstance(obj, dict):
        items = list(obj.items())
        rnd.shuffle(items)
        return {k: _shuffled(v, rnd) for k, v in items}
    if isinstance(obj, list):
        return [_shuffled(v, rnd) for v in obj]
    return obj


@settings(max_examples=150, deadline=None)
@given(model=st.dictionaries(st.text(max_size=5), _values, max_size=6), rnd=st.randoms())
def test_hash_model_is_invariant_under_key_order(model: dict, rnd: random.Random) -> None:
    shuffled = _shuffled(model, rnd)
    assert hash_model(shuffled) == hash_model(model)
    assert json.loads(prov_mod.canonical_json(shuffled)) == model
