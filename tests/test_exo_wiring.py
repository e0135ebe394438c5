"""Wiring of the exoskeleton into the pipeline: desired gait from a simulated gait, the tracking
HDF5 and summary CSV, and ``kneeexo exo-track``.

Simulation inputs are (a) a synthetic walking file written here (normative curves on a 1 s
stride, every normalized gait-cycle point a sample, so the gait summary returns the curves
exactly), (b) a real run of the shipped Ong 2019 parameters, which falls at 0.32 s, and (c) a
real walking run of config/params/normal_self.par once that file is shipped.
"""

from __future__ import annotations

import csv
import dataclasses
import json
from pathlib import Path

import h5py
import numpy as np
import pytest

from kneeexo.analysis.gait import gait_summary
from kneeexo.cli import main
from kneeexo.data import STANDARD_GRAVITY, normative_gait
from kneeexo.exo import DesiredGait, load_exo_config, set_metrics, track_sets
from kneeexo.exo.gait_input import ExoInputError, desired_from_simulation, load_simulation_gait
from kneeexo.exo.metrics import stage_metrics
from kneeexo.exo.output import (
    STAGE_SUMMARY_COLUMNS,
    SUMMARY_COLUMNS,
    exo_config_dict,
    read_tracking_metrics,
    summary_rows,
    write_summary_csv,
    write_tracking,
)
from kneeexo.exo.pipeline import (
    exo_stages,
    exo_stages_step,
    exo_stages_summary,
    exo_summary,
    exo_track,
    exo_track_step,
)
from kneeexo.exo.schedule import blend_gaits, run_schedule
from kneeexo.io import read_attrs, read_group_attrs, read_group_frame, write_result

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "config" / "exo.yaml"
FALLING_PARAMS = ROOT / "config" / "controller" / "ong2019_dr_best.par"  # falls at 0.32 s
WALKING_PARAMS = ROOT / "config" / "params" / "normal_self.par"
METRIC_KEYS = {"B_d", "K_d", "knee_rmse_deg", "hip_rmse_deg",
               "knee_max_dev_during_disturbance_deg", "recovery_time_s", "knee_torque_rmse_Nm"}

HZ = 100  # samples per second
MASS = 62.5  # kg, deliberately not the config's body mass
STRIKES = np.arange(0.5, 7.0, 1.0)  # right heel strikes [s]: 1 s strides, 4 after the 2 s skip
END_S = 7.0


def _one_error_line(capsys) -> str:
    err = capsys.readouterr().err
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("kneeexo: error: ") and "Traceback" not in err
    return lines[0]


@pytest.fixture(scope="module")
def cfg():
    return load_exo_config(CONFIG)


@pytest.fixture(scope="module")
def short_cfg(cfg):
    """The shipped config with 2 cycles per run (fast; the metrics code does not care)."""
    return dataclasses.replace(cfg, tracking=dataclasses.replace(cfg.tracking, n_cycles=2))


@pytest.fixture(scope="module")
def normal(cfg) -> DesiredGait:
    return DesiredGait.from_normative(normative_gait(), cfg.tracking.body_mass_kg,
                                      cfg.tracking.cycle_s)


# --------------------------------------------------------------------------------------------
# DesiredGait.from_summary


def _summary_of(df, stride_s: float = 1.1) -> dict:
    """A gait_summary-shaped dict holding the normative mean curves (per kg)."""
    return {
        "strides": 5, "fell": False, "stride_duration_s": stride_s,
        "gait_cycle_pct": df["gait_cycle_pct"].tolist(),
        "hip_flexion_deg": df["hip_flexion_deg_mean"].tolist(),
        "knee_flexion_deg": df["knee_flexion_deg_mean"].tolist(),
        "hip_moment_Nm_per_kg": df["hip_moment_Nm_per_kg_mean"].tolist(),
        "knee_moment_Nm_per_kg": df["knee_moment_Nm_per_kg_mean"].tolist(),
    }


def test_from_summary_round_trip_and_signs() -> None:
    df = normative_gait()
    summary = _summary_of(df, stride_s=1.1)
    d = DesiredGait.from_summary(summary, MASS)
    ref = DesiredGait.from_normative(df, MASS, 1.1)
    assert d.cycle_s == 1.1  # the summary's stride duration
    for name in ("gait_cycle_pct", "hip_deg", "knee_deg", "hip_moment_Nm", "knee_moment_Nm"):
        np.testing.assert_array_equal(getattr(d, name), getattr(ref, name), err_msg=name)
    # moments: per kg x mass, internal and extension positive as in the summary
    for joint in ("hip", "knee"):
        np.testing.assert_allclose(getattr(d, f"{joint}_moment_Nm"),
                                   MASS * np.asarray(summary[f"{joint}_moment_Nm_per_kg"]))
    # the exo's torques are flexion positive: an extension moment is a negative knee torque
    i = int(np.argmax(summary["knee_moment_Nm_per_kg"]))  # loading response, extension
    t = np.array([summary["gait_cycle_pct"][i] / 100.0 * d.cycle_s])
    assert summary["knee_moment_Nm_per_kg"][i] > 0.1
    assert d.joint_torque(t)[0, 1] == pytest.approx(-MASS * summary["knee_moment_Nm_per_kg"][i])
    q_d = d.angles(t)[0][0]
    assert np.rad2deg(q_d[1]) == pytest.approx(summary["knee_flexion_deg"][i])  # flexion +

    assert DesiredGait.from_summary(summary, MASS, cycle_s=0.9).cycle_s == 0.9
    with pytest.raises(ValueError, match="no steady strides"):
        DesiredGait.from_summary({**summary, "strides": 0, "knee_flexion_deg": []}, MASS)
    with pytest.raises(ValueError, match="body_mass_kg"):
        DesiredGait.from_summary(summary, 0.0)


# --------------------------------------------------------------------------------------------
# a synthetic walking simulation file


def _series(name: str, columns: dict[str, np.ndarray], unit: str) -> tuple[np.ndarray, dict]:
    return (np.stack(list(columns.values()), axis=1),
            {"unit": unit, "description": name, "columns": list(columns)})


def write_synthetic_walk(path: Path, status_name: str = "completed",
                         knee_scale: float = 1.0) -> dict:
    """Normative free-speed curves on 1 s strides (right leg), written as kind "simulation";
    ``knee_scale`` scales the knee flexion (a stiff-kneed patient below 1).

    The GRF sample at each strike equals the 0.1 BW threshold, so the detected strike is the
    sample; 100 samples per stride make every 1 % gait-cycle point a sample. Returns the
    curves the summary must give back (101 points, per kg for the moments)."""
    df = normative_gait()
    t = np.arange(int(round(END_S * HZ)) + 1) / HZ
    pct = np.mod(t - STRIKES[0], 1.0) * 100.0
    pct[np.isclose(pct, 100.0)] = 0.0

    def curve(col: str) -> np.ndarray:
        return np.interp(pct, df["gait_cycle_pct"], df[col])

    hip, knee = curve("hip_flexion_deg_mean"), knee_scale * curve("knee_flexion_deg_mean")
    hip_m, knee_m = curve("hip_moment_Nm_per_kg_mean"), curve("knee_moment_Nm_per_kg_mean")
    bw = MASS * STANDARD_GRAVITY
    fy = np.zeros_like(t)
    for s in STRIKES:
        i = int(round(s * HZ))
        fy[i] = 0.1 * bw
        fy[i + 1 : i + 60] = bw
    zeros = np.zeros_like(t)
    coords = {f"{c}_{leg}": zeros for leg in ("r", "l") for c in
              ("hip_flexion", "knee_angle", "ankle_angle")}
    q = {**coords, "hip_flexion_r": np.deg2rad(hip), "knee_angle_r": -np.deg2rad(knee)}
    # OpenSim generalized forces: hip + flexion, knee + extension
    net = {**coords, "hip_flexion_r": -hip_m * MASS, "knee_angle_r": knee_m * MASS}
    time = (t, {"unit": "s", "description": "time"})
    groups = {
        "coordinates": {"time": time, "q": _series("q", q, "rad")},
        "moments": {"time": time, "net": _series("net", net, "N*m")},
        "grf": {"time": time, "fy": _series("fy", {"r": fy, "l": zeros}, "N")},
        "gait": {"time": time, "leg_state": _series(
            "leg_state", {"r": np.zeros(t.size, np.int64), "l": np.zeros(t.size, np.int64)}, "1")},
        "com": {"time": time, "position": _series("position", {"x": 1.2 * t, "y": zeros + 1.0},
                                                   "m")},
    }
    attrs = {"total_mass_kg": MASS, "status": 0 if status_name == "completed" else 1,
             "status_name": status_name, "simulated_s": END_S, "scenario": "synthetic"}
    write_result(path, "simulation", groups, attrs, {"seed": 1})
    one = np.append(np.arange(100.0), 0.0)  # the summary's 0..100 %: 100 % = next stride's 0 %

    def expected(col: str) -> np.ndarray:
        return np.interp(one, df["gait_cycle_pct"], df[col])

    return {"hip_flexion_deg": expected("hip_flexion_deg_mean"),
            "knee_flexion_deg": knee_scale * expected("knee_flexion_deg_mean"),
            "hip_moment_Nm_per_kg": expected("hip_moment_Nm_per_kg_mean"),
            "knee_moment_Nm_per_kg": expected("knee_moment_Nm_per_kg_mean")}


@pytest.fixture(scope="module")
def walk(tmp_path_factory) -> tuple[Path, dict]:
    path = tmp_path_factory.mktemp("walk") / "walk.h5"
    return path, write_synthetic_walk(path)


def test_desired_from_simulation_file(walk) -> None:
    path, expected = walk
    d = desired_from_simulation(path)
    summary = gait_summary(path)
    assert summary["strides"] == 4 and summary["stride_duration_s"] == pytest.approx(1.0)
    assert d.cycle_s == summary["stride_duration_s"]
    np.testing.assert_allclose(d.gait_cycle_pct, np.arange(101.0))
    np.testing.assert_allclose(d.hip_deg, expected["hip_flexion_deg"], atol=1e-9)
    np.testing.assert_allclose(d.knee_deg, expected["knee_flexion_deg"], atol=1e-9)
    # the model's total mass turns N m/kg into N m; extension stays positive
    np.testing.assert_allclose(d.knee_moment_Nm, MASS * expected["knee_moment_Nm_per_kg"],
                               atol=1e-9)
    np.testing.assert_allclose(d.hip_moment_Nm, MASS * expected["hip_moment_Nm_per_kg"],
                               atol=1e-9)
    _, info = load_simulation_gait(path)
    assert info["file"] == str(path) and info["total_mass_kg"] == MASS
    assert info["strides"] == 4 and info["scenario"] == "synthetic"


def test_unusable_simulation_files(tmp_path: Path, walk) -> None:
    fallen = tmp_path / "fallen.h5"
    write_synthetic_walk(fallen, status_name="fell")  # fell at the end, 4 strides before
    with pytest.raises(ExoInputError, match=f"{fallen}: the gait fell"):
        desired_from_simulation(fallen)
    with h5py.File(walk[0]) as fh:  # not a simulation: same groups, other kind
        groups = {g: {n: (fh[g][n][()], dict(fh[g][n].attrs)) for n in fh[g]} for g in fh}
        for g in groups.values():
            for _, a in g.values():
                if "columns" in a:
                    a["columns"] = [c.decode() if isinstance(c, bytes) else c
                                    for c in a["columns"]]
    other = tmp_path / "other.h5"
    write_result(other, "exo", groups, {"total_mass_kg": MASS}, {"seed": 1})
    with pytest.raises(ExoInputError, match=f"{other}: a 'exo' result, expected a simulation"):
        desired_from_simulation(other)
    with pytest.raises(FileNotFoundError):
        desired_from_simulation(tmp_path / "missing.h5")


# --------------------------------------------------------------------------------------------
# the tracking HDF5 and the summary CSV


@pytest.fixture(scope="module")
def tracked(tmp_path_factory, normal, short_cfg):
    results = track_sets(normal, short_cfg)
    metrics = set_metrics(results, short_cfg.tracking.recovery_fraction)
    path = tmp_path_factory.mktemp("exo") / "normal.h5"
    write_tracking(path, "normal", results, normal, short_cfg, metrics=metrics,
                   command=["pytest"])
    return path, results, metrics


def test_tracking_file_layout_and_units(tracked, normal, short_cfg) -> None:
    path, results, _ = tracked
    attrs = read_attrs(path)
    assert attrs["kind"] == "exo" and attrs["scenario"] == "normal"
    assert attrs["source_simulation"] == "normative" and attrs["n_sets"] == 3
    assert attrs["config"] == json.loads(json.dumps(exo_config_dict(short_cfg)))
    assert attrs["config"]["impedance_sets"][1] == {"B_d": 50.0, "K_d": 500.0}
    assert attrs["command"] == ["pytest"]
    with h5py.File(path) as fh:
        assert sorted(fh) == ["desired_gait", "set_0", "set_1", "set_2"]
        datasets = []
        fh.visititems(lambda name, obj: datasets.append((name, obj))
                      if isinstance(obj, h5py.Dataset) else None)
        assert len(datasets) == 3 * 10 + 5
        for name, ds in datasets:
            assert ds.attrs["unit"] and ds.attrs["description"], name
            if ds.ndim == 2:
                assert list(ds.attrs["columns"]) == ["hip", "knee"], name
        g = fh["set_1"]
        assert g["angle"].attrs["unit"] == "deg" and g["torque_commanded"].attrs["unit"] == "N*m"
        r = results[1]
        np.testing.assert_array_equal(g["time"][()], r.t)
        np.testing.assert_array_equal(g["angle_desired"][()], np.rad2deg(r.q_d))
        np.testing.assert_array_equal(g["angle"][()], np.rad2deg(r.q))
        np.testing.assert_array_equal(g["torque_desired"][()], r.tau_desired)
        np.testing.assert_array_equal(g["torque_commanded"][()], r.tau_cmd)
        np.testing.assert_array_equal(g["torque_disturbance"][()], r.tau_disturbance)
        np.testing.assert_array_equal(fh["desired_gait/knee_moment"][()], normal.knee_moment_Nm)
    frame = read_group_frame(path, "set_0")
    assert frame.index.name == "time" and "angle.knee" in frame.columns
    assert read_group_attrs(path, "desired_gait") == {"cycle_s": normal.cycle_s}


def test_tracking_file_gives_back_the_metrics(tracked) -> None:
    path, _, metrics = tracked
    back = read_tracking_metrics(path)
    assert back == metrics
    for b, m in zip(back, metrics, strict=True):
        assert set(b) >= METRIC_KEYS
        assert {k: type(v) for k, v in b.items()} == {k: type(v) for k, v in m.items()}
    assert (back[1]["B_d"], back[1]["K_d"]) == (50.0, 500.0)


def test_write_result_group_attrs_must_name_written_groups(tmp_path: Path) -> None:
    groups = {"g": {"x": (np.zeros(3), {"unit": "1", "description": "x"})}}
    with pytest.raises(ValueError, match="group_attrs for groups not written"):
        write_result(tmp_path / "r.h5", "x", groups, {}, {}, group_attrs={"h": {"a": 1}})
    assert not list(tmp_path.iterdir())


def test_summary_csv(tmp_path: Path, tracked) -> None:
    _, _, metrics = tracked
    rows = summary_rows({"normal": metrics, "hams_weak_mild": metrics[:2]})
    out = tmp_path / "summary.csv"
    write_summary_csv(out, rows)
    assert [p.name for p in tmp_path.iterdir()] == ["summary.csv"]  # no temp file left
    with out.open(newline="") as fh:
        table = list(csv.DictReader(fh))
        fh.seek(0)
        header = next(csv.reader(fh))
    assert tuple(header[: len(SUMMARY_COLUMNS)]) == SUMMARY_COLUMNS
    assert set(header) == {"scenario", "tracked", *metrics[0]}  # every metric, once
    assert {r["tracked"] for r in table} == {"True"}
    assert [r["scenario"] for r in table] == ["normal"] * 3 + ["hams_weak_mild"] * 2
    for row, m in zip(table, metrics + metrics[:2], strict=True):
        for key in ("B_d", "K_d", "knee_rmse_deg", "recovery_time_s", "knee_torque_rmse_Nm"):
            assert float(row[key]) == m[key]  # repr: exact round trip
        assert row["recovered"] == str(m["recovered"])

    jsons = {}
    for name, part in (("normal", metrics), ("other", metrics[:1])):
        jsons[name] = tmp_path / f"{name}.json"
        jsons[name].write_text(json.dumps(part))
    again = tmp_path / "exo" / "summary.csv"
    assert exo_summary(jsons, again) == summary_rows({"normal": metrics, "other": metrics[:1]})
    assert len(again.read_text().splitlines()) == 1 + 4
    bad = tmp_path / "bad.json"
    bad.write_text("{}")
    with pytest.raises(ExoInputError, match="bad.json: expected a JSON list"):
        exo_summary({"x": bad}, again)


# --------------------------------------------------------------------------------------------
# kneeexo exo-track


def test_cli_exo_track_synthetic_walk(tmp_path: Path, walk, capsys) -> None:
    path, _ = walk
    out, stem = tmp_path / "o" / "walk_exo.h5", tmp_path / "fig" / "walk_fig12"
    argv = ["exo-track", str(path), "--config", str(CONFIG), "--json", "--out", str(out),
            "--figure", str(stem)]
    assert main(argv) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [(r["B_d"], r["K_d"]) for r in rows] == [(10.0, 5000.0), (50.0, 500.0), (50.0, 5000.0)]
    for r in rows:
        assert set(r) >= METRIC_KEYS
        assert r["cycle_s"] == pytest.approx(1.0)  # the simulated stride, not the config's
    assert read_tracking_metrics(out) == rows
    attrs = read_attrs(out)
    assert attrs["source_simulation"] == str(path) and attrs["scenario"] == "synthetic"
    assert attrs["source_total_mass_kg"] == MASS and attrs["command"] == ["kneeexo", *argv]
    assert stem.with_suffix(".png").stat().st_size > 0
    assert stem.with_suffix(".svg").stat().st_size > 0

    assert exo_track(path, CONFIG) == rows  # the package function behind the command


def test_cli_exo_track_user_errors(tmp_path: Path, walk, capsys) -> None:
    bad = tmp_path / "exo.yaml"
    bad.write_text(CONFIG.read_text().replace("n_cycles: 10", "n_cycles: 0"))
    assert main(["exo-track", str(walk[0]), "--config", str(bad)]) == 2
    line = _one_error_line(capsys)
    assert str(bad) in line and "tracking.n_cycles" in line
    assert main(["exo-track", str(tmp_path / "none.h5"), "--config", str(CONFIG)]) == 2
    assert "none.h5" in _one_error_line(capsys)


def test_cli_exo_track_on_a_fallen_simulation(tmp_path: Path, capsys) -> None:
    sim = tmp_path / "fell.h5"
    assert main(["simulate", "--scenario", "normal", "--params", str(FALLING_PARAMS),
                 "--duration", "3", "--out", str(sim)]) == 0
    capsys.readouterr()
    out = tmp_path / "exo.h5"
    assert main(["exo-track", str(sim), "--config", str(CONFIG), "--json",
                 "--out", str(out)]) == 2
    line = _one_error_line(capsys)
    assert line == f"kneeexo: error: no steady strides in {sim} (fell after 0.32 s)"
    assert not out.exists()


def test_pipeline_step_marks_a_fallen_gait_as_not_tracked(tmp_path: Path, capsys) -> None:
    sim = tmp_path / "fell.h5"
    assert main(["simulate", "--scenario", "normal", "--params", str(FALLING_PARAMS),
                 "--duration", "3", "--out", str(sim)]) == 0
    files = {"out": tmp_path / "exo.h5", "json_out": tmp_path / "m.json",
             "figure_stem": tmp_path / "fig"}
    metrics = exo_track_step(sim, CONFIG, scenario="fell", **files)
    reason = f"no steady strides in {sim} (fell after 0.32 s)"
    assert metrics == [{"tracked": False, "reason": reason}]
    assert json.loads(files["json_out"].read_text()) == metrics
    with h5py.File(files["out"]) as fh:
        attrs = read_attrs(fh)
        assert (attrs["tracked"], attrs["reason"], attrs["n_sets"]) == (False, reason, 0)
        assert list(fh) == []  # no tracking groups: nothing that could pass for a result
    assert (tmp_path / "fig.png").stat().st_size > 0 and (tmp_path / "fig.svg").exists()
    rows = exo_summary({"fell": files["json_out"]}, tmp_path / "summary.csv")
    assert rows == [{"scenario": "fell", "tracked": False, "reason": reason}]
    # anything else than an untrackable gait still fails loudly
    with pytest.raises(ExoInputError, match="expected a simulation"):
        exo_track_step(files["out"], CONFIG, scenario="x", **files)


@pytest.mark.skipif(not WALKING_PARAMS.exists(),
                    reason=f"{WALKING_PARAMS.relative_to(ROOT)} (the shipped optimized normal "
                    "gait) does not exist yet")
def test_cli_exo_track_on_a_simulated_walk(tmp_path: Path, capsys) -> None:
    sim = tmp_path / "walk.h5"
    # 5 s: strides count from 2 s on, so 3 s leaves none at ~1.1-1.3 s per stride
    assert main(["simulate", "--scenario", "normal", "--params", str(WALKING_PARAMS),
                 "--duration", "5", "--out", str(sim)]) == 0
    capsys.readouterr()
    out = tmp_path / "exo.h5"
    assert main(["exo-track", str(sim), "--config", str(CONFIG), "--json",
                 "--out", str(out)]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert len(rows) == 3 and all(set(r) >= METRIC_KEYS for r in rows)
    assert read_tracking_metrics(out) == rows
    summary = gait_summary(sim)
    d = desired_from_simulation(sim)
    mass = read_attrs(sim)["total_mass_kg"]
    np.testing.assert_allclose(d.knee_moment_Nm, np.asarray(summary["knee_moment_Nm_per_kg"])
                               * mass)
    assert rows[0]["cycle_s"] == pytest.approx(summary["stride_duration_s"])


# --------------------------------------------------------------------------------------------
# the rehabilitation stages (rules exo_stages, exo_stages_summary)


def test_stage_step_blends_the_patient_toward_the_normal_gait(tmp_path: Path, walk,
                                                              short_cfg) -> None:
    normal_sim, _ = walk
    patient_sim = tmp_path / "stiff.h5"
    write_synthetic_walk(patient_sim, knee_scale=0.6)
    config = tmp_path / "exo.yaml"  # the shipped config with 2 cycles per run (fast)
    config.write_text(CONFIG.read_text().replace("n_cycles: 10", "n_cycles: 2"))
    files = {"out": tmp_path / "s" / "stiff.h5", "json_out": tmp_path / "s" / "stiff.json",
             "figure_stem": tmp_path / "s" / "stiff"}
    metrics = exo_stages_step(patient_sim, normal_sim, config, scenario="stiff",
                              command=["pytest"], **files)

    # the same as the package's pieces called by hand: schedule, then metrics
    patient, normal = (desired_from_simulation(p) for p in (patient_sim, normal_sim))
    cfg = load_exo_config(config)
    assert cfg.stages == short_cfg.stages
    runs = run_schedule(patient, normal, cfg)
    assert metrics == stage_metrics(runs, cfg.tracking.recovery_fraction)
    assert [m["stage"] for m in metrics] == ["passive", "assisted", "active"]
    assert json.loads(files["json_out"].read_text()) == metrics
    assert read_tracking_metrics(files["out"]) == metrics
    attrs = read_attrs(files["out"])
    assert attrs["stages"] == ["passive", "assisted", "active"] and attrs["n_sets"] == 3
    assert attrs["normal_simulation"] == str(normal_sim)
    assert attrs["source_simulation"] == str(patient_sim) and attrs["scenario"] == "stiff"
    with h5py.File(files["out"]) as fh:
        np.testing.assert_allclose(fh["desired_gait/knee_flexion"][()], patient.knee_deg)
        np.testing.assert_allclose(fh["normal_gait/knee_flexion"][()], normal.knee_deg)
        assert read_group_attrs(fh, "normal_gait")["source_simulation"] == str(normal_sim)
        for i, ((stage, r), w) in enumerate(zip(runs, (0.0, 0.5, 1.0), strict=True)):
            assert stage.blend == w
            np.testing.assert_array_equal(fh[f"set_{i}/angle_desired"][()], np.rad2deg(r.q_d))
            np.testing.assert_array_equal(fh[f"set_{i}/angle"][()], np.rad2deg(r.q))
        assigned = fh["set_1/angle_desired"][()][:, 1]
    # the assisted stage's target is the half-way blend: its knee is 0.8 x the normal knee
    half = blend_gaits(patient, normal, 0.5)
    np.testing.assert_allclose(half.knee_deg[1:-1], 0.8 * normal.knee_deg[1:-1], atol=1e-9)
    np.testing.assert_allclose(assigned, np.rad2deg(half.angles(runs[1][1].t)[0][:, 1]),
                               rtol=0.0, atol=1e-9)
    for ext in (".png", ".svg"):
        assert files["figure_stem"].with_suffix(ext).stat().st_size > 1000
    assert exo_stages(patient_sim, normal_sim, config) == metrics  # no files asked for

    table = tmp_path / "stages.csv"
    rows = exo_stages_summary({"stiff": files["json_out"]}, table)
    with table.open(newline="") as fh:
        header = next(csv.reader(fh))
    assert tuple(header[: len(STAGE_SUMMARY_COLUMNS)]) == STAGE_SUMMARY_COLUMNS
    assert [(r["scenario"], r["stage"]) for r in rows] == [
        ("stiff", "passive"), ("stiff", "assisted"), ("stiff", "active")]


def test_stage_step_marks_a_fallen_patient_or_normal_gait(tmp_path: Path, walk) -> None:
    fallen = tmp_path / "fell.h5"
    write_synthetic_walk(fallen, status_name="fell")
    for patient, normal in ((fallen, walk[0]), (walk[0], fallen)):
        files = {"out": tmp_path / "x.h5", "json_out": tmp_path / "x.json",
                 "figure_stem": tmp_path / "x"}
        metrics = exo_stages_step(patient, normal, CONFIG, scenario="x", **files)
        [row] = metrics
        assert row["tracked"] is False and f"{fallen}: the gait fell" in row["reason"]
        attrs = read_attrs(files["out"])
        assert (attrs["tracked"], attrs["n_sets"]) == (False, 0)
        assert attrs["source_simulation"] == str(patient)
        assert attrs["normal_simulation"] == str(normal)
        assert json.loads(files["json_out"].read_text()) == metrics
