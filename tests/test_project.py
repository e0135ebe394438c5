"""The project's files found wherever the command runs (kneeexo.project), and the package
data that makes a pip-installed ``kneeexo`` carry them."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from kneeexo.project import (
    PACKAGE_CONFIG,
    project_file,
    resolve_config_paths,
    shipped_params,
    speed_tag,
    speed_value,
)

ROOT = Path(__file__).resolve().parents[1]
MODEL = "config/model/ong2019.yaml"


def test_the_package_config_is_the_checkouts_config() -> None:
    # one copy: kneeexo/data/config is a link to config/, so the two can never disagree
    assert PACKAGE_CONFIG.resolve() == (ROOT / "config").resolve()


def test_a_project_file_is_found_in_order(tmp_path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    shipped = str(PACKAGE_CONFIG / "model" / "ong2019.yaml")
    assert project_file(MODEL) == shipped  # nothing local: the shipped file
    base = tmp_path / "study"
    (base / "config" / "model").mkdir(parents=True)
    (base / MODEL).write_text("x")
    assert project_file(MODEL, [base]) == str(base / MODEL)  # a base before the package
    (tmp_path / "config" / "model").mkdir(parents=True)
    (tmp_path / MODEL).write_text("y")
    assert project_file(MODEL, [base]) == MODEL  # the working directory first
    assert project_file("/abs/none.yaml") == "/abs/none.yaml"
    assert project_file("config/model/none.yaml") == "config/model/none.yaml"  # as given


def test_config_paths_resolve_and_the_original_is_untouched(tmp_path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    cfg = {"model": {"file": MODEL},
           "optimization": {"controller": "config/controller/ong2019.yaml",
                            "init": "config/controller/ong2019_dr_best.par"}}
    out = resolve_config_paths(cfg)
    assert cfg["model"]["file"] == MODEL
    for section, key in (("model", "file"), ("optimization", "controller"),
                         ("optimization", "init")):
        assert Path(out[section][key]).is_file()
        assert Path(out[section][key]).is_relative_to(PACKAGE_CONFIG)


def test_speed_tags_round_trip() -> None:
    for speed, tag in (("self", "self"), (None, "self"), (0.6, "0p6"), ("1.0", "1p0"),
                       ("1p4", "1p4")):
        assert speed_tag(speed) == tag
    assert speed_value("0p6") == "0.6" and speed_value("self") == "self"
    assert Path(shipped_params("normal", 1.4)).name == "normal_1p4.par"
    assert Path(shipped_params("normal", "1p4")).is_file()


def _kneeexo(cwd: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "kneeexo", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=600)


def test_the_command_works_from_an_empty_folder(tmp_path) -> None:
    proc = _kneeexo(tmp_path, "simulate", "--scenario", "normal", "--duration", "4",
                    "--out", "gait.h5")
    assert proc.returncode == 0, proc.stderr
    assert "completed after 4.000 s" in proc.stdout
    proc = _kneeexo(tmp_path, "exo-track", "gait.h5", "--json")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.count('"knee_rmse_deg"') == 3  # the shipped exo config's three sets
    proc = _kneeexo(tmp_path, "scenarios", "--names")
    assert proc.returncode == 0 and len(proc.stdout.split()) == 19
    assert sorted(p.name for p in tmp_path.iterdir()) == ["gait.h5"]


def test_a_study_folders_own_model_takes_precedence(tmp_path) -> None:
    # a broken local copy must be the file read, which the error then names
    (tmp_path / "config" / "model").mkdir(parents=True)
    (tmp_path / MODEL).write_text("model: [")
    proc = _kneeexo(tmp_path, "simulate", "--scenario", "normal", "--duration", "0.1",
                    "--out", "gait.h5")
    assert proc.returncode == 2
    assert MODEL in proc.stderr and str(PACKAGE_CONFIG) not in proc.stderr


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("wheel")
    proc = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w",
                           str(out), str(ROOT)], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    (path,) = out.glob("kneeexo-*.whl")
    return path


def test_the_wheel_carries_the_projects_files(wheel: Path) -> None:
    with zipfile.ZipFile(wheel) as zf:
        names = set(zf.namelist())
        for f in sorted((ROOT / "config").rglob("*")):
            if f.is_file():
                arc = "kneeexo/data/config/" + f.relative_to(ROOT / "config").as_posix()
                assert arc in names, arc
                assert zf.read(arc) == f.read_bytes(), arc
        assert "kneeexo/schemas/config.schema.yaml" in names
