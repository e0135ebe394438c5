"""The patient adapts to the exoskeleton (kneeexo.exo_loop): settings, the re-optimization
step (resumable, the device in its result file) and the prescription table. The quick
profile's `snakemake exo_loop` end to end is in tests/test_pipeline.py (with the study it
starts from)."""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np
import pytest

from kneeexo.config import ConfigError, load_config
from kneeexo.exo_loop.prescription import best_settings, prescription_rows
from kneeexo.exo_loop.reoptimize import exo_loop_step, load_settings
from kneeexo.exo_loop.settings import reference_from_summary, worn_device
from kneeexo.io import read_attrs
from kneeexo.project import resolve_config_paths

ROOT = Path(__file__).resolve().parents[1]
EXO = ROOT / "config" / "exo.yaml"
SCENARIO = "hams_weakness_mild"
CHANGES = {"hamstrings_r": {"max_isometric_force": 0.25},
           "hamstrings_l": {"max_isometric_force": 0.25}}


def _cfg(**exo_loop):
    over = {"optimization": {"popsize": 6, "duration_s": 3.0, "workers": 1},
            "simulation": {"duration_s": 6.0}, "exo_loop": {"max_generations": 1, **exo_loop}}
    return resolve_config_paths(load_config(ROOT / "config" / "config.yaml", overrides=over),
                                [ROOT])


def test_settings_are_the_exo_sets_plus_transparent():
    settings = load_settings(_cfg(), EXO)
    assert list(settings) == ["b10_k5000", "b50_k500", "b50_k5000", "transparent"]
    assert settings["b50_k500"].B_d == 50.0 and settings["b50_k500"].K_d == 500.0
    assert settings["b10_k5000"].law == "pd_ff" and settings["transparent"].law == "transparent"
    assert list(load_settings(_cfg(transparent=False, law="paper_eq20"), EXO)) == [
        "b10_k5000", "b50_k500", "b50_k5000"]
    with pytest.raises(ConfigError, match="exo_loop.law"):
        _cfg(law="pid")
    with pytest.raises(ConfigError, match="exo_loop.mass.thigh_gram"):
        _cfg(mass={"thigh_gram": 3})


@pytest.fixture(scope="module")
def normal_h5(tmp_path_factory) -> Path:
    """The shipped normal gait, 6 s, as a result file (the device's reference)."""
    from kneeexo.optim.objective import run_gait
    from kneeexo.optim.run import make_task
    from kneeexo.sim.output import write_simulation

    cfg = _cfg()
    task = make_task(cfg, "self", ROOT / "config" / "params" / "normal_self.par")
    res = run_gait(task, task.params.value, record_hz=100, duration_s=6.0)
    path = tmp_path_factory.mktemp("normal") / "normal.h5"
    write_simulation(path, task.model, res, cfg, 1, ["test"])
    return path


def test_worn_device_from_the_config(normal_h5):
    from kneeexo.analysis.gait import gait_summary
    from kneeexo.optim.run import make_task

    cfg = _cfg(sides="r", joints="hip_knee")
    summary = gait_summary(normal_h5)
    ref, stride = reference_from_summary(summary)
    assert ref.shape == (2, 3, 101) and stride == pytest.approx(summary["stride_duration_s"])
    # knee reference in OpenSim signs: -knee flexion
    assert np.allclose(ref[1, 0, :100], -np.radians(summary["knee_flexion_deg"][:100]))
    task = make_task(cfg, "self", ROOT / "config" / "params" / "normal_self.par")
    s = load_settings(cfg, EXO)["b50_k500"]
    worn = worn_device(task.model, s, cfg["exo_loop"], ref, stride, 2400)
    assert worn.model.total_mass == pytest.approx(task.model.total_mass + 1.4, rel=1e-13)
    assert worn.arrays.on.tolist() == [[1.0, 1.0], [0.0, 0.0]]
    assert worn.arrays.torque_limit.tolist() == [14.0, 14.0]
    assert worn.arrays.stiffness.tolist() == [500.0, 500.0]


def test_reoptimization_resumes_and_records_the_device(normal_h5, tmp_path):
    par0 = ROOT / "config" / "params" / "normal_self.par"
    files = dict(run_dir=tmp_path / "run", sim=tmp_path / "a.h5", par=tmp_path / "a.par")
    exo_loop_step(_cfg(), SCENARIO, "b50_k500", par0, normal_h5, EXO, **files,
                  muscle_changes=CHANGES, command=["test"])
    summary = exo_loop_step(_cfg(max_generations=2), SCENARIO, "b50_k500", par0, normal_h5,
                            EXO, **files, muscle_changes=CHANGES, command=["test"])
    assert summary["generations"] == 2 and len(summary["telemetry"]) == 2
    with h5py.File(files["sim"]) as fh:
        attrs = read_attrs(fh)
        assert "tau_device" in fh["moments"] and "device" in fh
        tau = fh["moments/tau_device"][()]
        power = fh["device/knee_power"][()]
    info = json.loads(attrs["exo_loop"])
    assert info["setting"] == "b50_k500" and info["torque_limit_Nm"] == 14.0
    assert attrs["device_mass_kg"] == pytest.approx(2.8)
    assert np.abs(tau).max() <= 14.0 + 1e-9 and np.abs(tau).max() > 0.0
    assert power.shape[1] == 2
    with pytest.raises(ValueError, match="accepted"):
        exo_loop_step(_cfg(), SCENARIO, "b1_k1", par0, normal_h5, EXO, **files)


def test_prescription_rows(normal_h5, tmp_path):
    par0 = ROOT / "config" / "params" / "normal_self.par"
    out = {}
    for setting in ("transparent", "b10_k5000"):
        files = dict(run_dir=tmp_path / setting, sim=tmp_path / f"{setting}.h5",
                     par=tmp_path / f"{setting}.par")
        exo_loop_step(_cfg(), "normal", setting, par0, normal_h5, EXO, **files,
                      command=["test"])
        out[setting] = files["sim"]
    # the normal gait as its own "impaired" scenario: zero RMSE and zero Table 2 deltas
    rows = prescription_rows(normal_h5, {"normal": normal_h5}, {"normal": out})
    base = next(r for r in rows if r["setting"] == "none")
    assert base["knee_rmse_deg"] == 0.0 and base["knee_angle_MS_delta"] == 0.0
    assert {r["setting"] for r in rows} == {"none", "transparent", "b10_k5000"}
    for r in rows:
        if r["setting"] != "none" and r["walked"]:
            assert r["knee_rmse_deg"] > 0.0
    assert sum(r["best"] for r in rows) <= 1


def test_best_setting_criterion():
    def row(setting, rmse, torque, walked=True):
        return {"scenario": "s", "setting": setting, "knee_rmse_deg": rmse,
                "rms_torque_Nm": torque, "walked": walked}

    rows = [row("none", 6.0, 0.0), row("a", 3.0, 9.0), row("b", 3.4, 2.0),
            row("c", 1.0, 1.0, walked=False)]
    best = best_settings(rows)["s"]
    assert best["setting"] == "b" and best["improves"]  # within 0.5 deg: less torque wins
    rows[2]["knee_rmse_deg"] = 3.6
    assert best_settings(rows)["s"]["setting"] == "a"
    assert not best_settings([row("none", 1.0, 0.0), row("a", 3.0, 1.0)])["s"]["improves"]


def test_outer_search_grid_settings_and_tradeoff(tmp_path):
    from kneeexo.exo_loop.figures import pareto, plot_tradeoff

    names = list(load_settings(_cfg(grid={"enabled": True, "B_d_Nm_s_per_rad": [10.0, 50.0],
                                          "K_d_Nm_per_rad": [500.0, 5000.0]}), EXO))
    # the grid point equal to a set is that set (one job), the others are new settings
    assert names == ["b10_k5000", "b50_k500", "b50_k5000", "b10_k500", "transparent"]
    pts = [(0.0, 6.0), (2.0, 3.0), (3.0, 3.5), (5.0, 1.0), (5.0, 2.0)]
    assert pareto(pts) == [0, 1, 3]
    rows = [{"scenario": "s", "muscle": "m", "setting": k, "walked": True, "best": k == "b",
             "knee_rmse_deg": y, "rms_torque_Nm": x}
            for k, (x, y) in zip("nabcd", pts, strict=True)]
    rows[0]["setting"] = "none"
    files = plot_tradeoff("m", rows, tmp_path / "tradeoff_m")
    assert [f.suffix for f in files] == [".png", ".svg"] and files[0].stat().st_size > 1000
