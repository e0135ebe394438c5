"""Tests of the kneeexo command (kneeexo.cli.main run in-process)."""

from __future__ import annotations

import json
import sys
import types
from pathlib import Path

import numpy as np
import pytest
import yaml

from kneeexo.cli import main
from kneeexo.io import ResultFileError, read_attrs
from kneeexo.model.spec import default_model_path
from kneeexo.sim.output import read_simulation

REPO = Path(__file__).resolve().parents[1]
MODEL = str(default_model_path())


def _one_error_line(capsys) -> str:
    err = capsys.readouterr().err
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("kneeexo: error: ")
    assert "Traceback" not in err
    return lines[0]


def test_simulate_writes_a_result(tmp_path: Path, capsys) -> None:
    out = tmp_path / "sub" / "run.h5"
    argv = [
        "simulate",
        "--model",
        MODEL,
        "--duration",
        "0.1",
        "--excitation",
        "0.1",
        "--out",
        str(out),
    ]
    assert main(argv) == 0
    assert str(out) in capsys.readouterr().out
    attrs = read_attrs(out)
    assert attrs["kind"] == "simulation"
    assert attrs["duration_s"] == pytest.approx(0.1)
    assert attrs["command"] == ["kneeexo", *argv]
    assert attrs["config"]["simulation"]["duration_s"] == pytest.approx(0.1)
    assert attrs["config"]["model"]["file"] == MODEL
    assert attrs["seed"] == attrs["config"]["seed"]
    frames = read_simulation(out)
    np.testing.assert_allclose(frames["muscles"]["excitation.hamstrings_r"], 0.1)


def test_simulate_reads_config_file(tmp_path: Path) -> None:
    cfg = tmp_path / "cfg.yaml"
    cfg.write_text(
        yaml.safe_dump(
            {
                "model": {"file": MODEL},
                "simulation": {"duration_s": 0.05, "record_hz": 200, "fall_height_fraction": 0.5},
                "seed": 11,
            }
        )
    )
    out = tmp_path / "run.h5"
    assert main(["simulate", "--config", str(cfg), "--out", str(out)]) == 0
    attrs = read_attrs(out)
    assert attrs["seed"] == 11
    assert attrs["steps"] == 120
    times = read_simulation(out)["coordinates"].index.to_numpy()
    assert times[1] - times[0] == pytest.approx(1 / 200)


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["simulate", "--model", "no/such/model.yaml", "--out", "x.h5"], "model file not found"),
        (["simulate", "--config", "no/such.yaml", "--out", "x.h5"], "cannot read config file"),
        (["simulate", "--excitation", "1.5", "--out", "x.h5"], "outside [0, 1]"),
        (["simulate", "--duration", "0", "--out", "x.h5"], "positive number"),
        (["simulate", "--duration", "1"], "--out"),
        (["config-check", "no/such.yaml"], "cannot read config file"),
        (["frobnicate"], "invalid choice"),
        ([], "required"),
    ],
)
def test_user_errors_exit_2_with_one_line(argv, needle, capsys, tmp_path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    assert needle in _one_error_line(capsys)
    assert not (tmp_path / "x.h5").exists()


def test_invalid_config_is_one_line(tmp_path: Path, capsys) -> None:
    cfg = tmp_path / "bad.yaml"
    cfg.write_text("simulation:\n  step_hz: fast\n")
    assert main(["config-check", str(cfg)]) == 2
    line = _one_error_line(capsys)
    assert str(cfg) in line and "simulation.step_hz" in line


def test_record_hz_must_divide_step_hz(tmp_path: Path, capsys) -> None:
    cfg = tmp_path / "cfg.yaml"
    cfg.write_text(f"model: {{file: {MODEL}}}\nsimulation: {{record_hz: 7}}\n")
    assert main(["simulate", "--config", str(cfg), "--out", str(tmp_path / "x.h5")]) == 2
    assert "record_hz" in _one_error_line(capsys)


def test_model_error_is_one_line(tmp_path: Path, capsys) -> None:
    cfg = tmp_path / "cfg.yaml"
    cfg.write_text("")
    # An existing file that is not a model: ModelError, one line.
    not_a_model = tmp_path / "model.yaml"
    not_a_model.write_text("- just\n- a list\n")
    argv = ["simulate", "--config", str(cfg), "--model", str(not_a_model), "--out", "x.h5"]
    assert main(argv) == 2
    assert "must be a mapping" in _one_error_line(capsys)


def test_config_check_prints_resolved_yaml(capsys) -> None:
    assert main(["config-check", str(REPO / "config" / "config.yaml")]) == 0
    resolved = yaml.safe_load(capsys.readouterr().out)
    assert resolved["simulation"]["step_hz"] == 2400
    assert set(resolved) >= {"model", "simulation", "seed", "results_dir", "bench"}


def test_config_check_fills_defaults(tmp_path: Path, capsys) -> None:
    cfg = tmp_path / "cfg.yaml"
    cfg.write_text("seed: 5\n")
    assert main(["config-check", str(cfg)]) == 0
    resolved = yaml.safe_load(capsys.readouterr().out)
    assert resolved["seed"] == 5
    assert resolved["simulation"]["duration_s"] == 10.0


def test_bench_missing_module_is_one_line(monkeypatch, capsys) -> None:
    monkeypatch.setitem(sys.modules, "kneeexo.benchmarks", None)  # import fails
    assert main(["bench", "--json"]) == 2
    assert "kneeexo.benchmarks" in _one_error_line(capsys)


def test_bench_runs_the_benchmarks_module(monkeypatch, capsys) -> None:
    calls = []
    fake = types.ModuleType("kneeexo.benchmarks")

    def run(quick: bool) -> dict:
        calls.append(quick)
        return {"us_per_step": 1.5, "quick": quick}

    fake.run = run
    monkeypatch.setitem(sys.modules, "kneeexo.benchmarks", fake)
    assert main(["bench", "--json", "--quick"]) == 0
    assert json.loads(capsys.readouterr().out) == {"us_per_step": 1.5, "quick": True}
    assert main(["bench"]) == 0
    assert "us_per_step: 1.5" in capsys.readouterr().out
    assert calls == [True, False]


def test_result_file_error_is_one_line(monkeypatch, capsys) -> None:
    fake = types.ModuleType("kneeexo.benchmarks")

    def run(quick: bool) -> dict:
        raise ResultFileError("old.h5: schema_version 9 is not supported\n(second line)")

    fake.run = run
    monkeypatch.setitem(sys.modules, "kneeexo.benchmarks", fake)
    assert main(["bench"]) == 2
    assert "old.h5: schema_version 9" in _one_error_line(capsys)
