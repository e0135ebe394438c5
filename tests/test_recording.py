"""Rerun recordings (kneeexo.recording): written from real simulations, read back with rerun's
own reader (rerun.chunk.RrdReader) and checked with `rerun rrd verify`."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import h5py
import numpy as np
import pytest

from kneeexo.analysis.gait import gait_summary
from kneeexo.cli import main
from kneeexo.io import ResultFileError
from kneeexo.recording import (
    RecordingError,
    blueprint_views,
    read_rrd,
    record_comparison,
    record_exo,
    record_scenario,
    verify_rrd,
)
from kneeexo.recording.rrd import rerun_binary
from kneeexo.sim.output import read_simulation

ROOT = Path(__file__).resolve().parents[1]
# the shipped 1.0 m/s gait: with a mild BFSH weakness it keeps walking (the self-selected one
# falls at 2.8 s)
PARAMS = ROOT / "config" / "params" / "normal_1p0.par"


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """5 s of the shipped normal gait (two steady strides after the 2 s transient), 5 s of a
    mild BFSH weakness (the normal 1.0 m/s parameters; it keeps walking), an open-loop run
    that falls, and the exo tracking of the normal gait."""
    d = tmp_path_factory.mktemp("recording")
    out = {name: d / f"{name}.h5" for name in ("normal", "bfsh", "fallen", "exo")}
    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(ROOT)  # the default config names the model file relative to the repository
        assert main(["simulate", "--scenario", "normal", "--duration", "5",
                     "--out", str(out["normal"])]) == 0
        assert main(["simulate", "--scenario", "bfsh_weakness_mild", "--params", str(PARAMS),
                     "--duration", "5", "--out", str(out["bfsh"])]) == 0
        assert main(["simulate", "--duration", "1", "--out", str(out["fallen"])]) == 0
        assert main(["exo-track", str(out["normal"]), "--config",
                     str(ROOT / "config" / "exo.yaml"), "--out", str(out["exo"])]) == 0
    return out


def _ns(t: np.ndarray) -> np.ndarray:
    return np.rint(np.asarray(t, float) * 1e9).astype(np.int64)


def _times(table) -> np.ndarray:
    return table.column("time").cast("int64").to_numpy()


def _scalars(table) -> np.ndarray:
    return np.array([row[0] for row in table.column("Scalars:scalars").to_pylist()])


def _packed(rgb: np.ndarray) -> np.ndarray:
    rgb = np.asarray(rgb, np.uint32)
    return (rgb[:, 0] << 24) | (rgb[:, 1] << 16) | (rgb[:, 2] << 8) | 0xFF


# --------------------------------------------------------------------------------------------
# scenario


def test_scenario_round_trip(runs: dict[str, Path], tmp_path: Path, model) -> None:
    rrd = tmp_path / "normal.rrd"
    info = record_scenario(runs["normal"], rrd)
    frames = read_simulation(runs["normal"])
    t = frames["coordinates"].index.to_numpy()
    assert info["n_frames"] == len(t) == 500
    assert info["bytes"] == rrd.stat().st_size > 0
    assert info["write_s"] < 1.0  # columnar logging: 5 s of gait in well under a second
    assert [p.name for p in tmp_path.iterdir()] == ["normal.rrd"]  # no temporary file left

    data = read_rrd(rrd)
    muscles = list(frames["muscles"].columns.str.removeprefix("activation.")
                   [frames["muscles"].columns.str.startswith("activation.")])
    expected = ({f"/walker/muscles/{m}" for m in muscles}
                | {f"/walker/segments/{s}_{leg}" for s in ("thigh", "shank", "foot")
                   for leg in "rl"}
                | {"/walker/segments/torso", "/walker/joints", "/walker/contact/r",
                   "/walker/grf/l", "/walker/state/r", "/gait_state/l",
                   "/plots/knee_flexion_deg/r", "/plots/hip_moment_Nm_per_kg/l",
                   "/plots/activation/hamstrings/r", "/plots/activation/gastroc/l",
                   "/plots/activation/bifemsh/r"})
    assert expected <= set(data)
    assert len(muscles) == 18
    for entity in ("/walker/joints", "/plots/knee_flexion_deg/r", "/walker/muscles/gastroc_l"):
        assert np.array_equal(_times(data[entity]), _ns(t)), entity  # the HDF5 time base

    q = frames["coordinates"]
    knee = _scalars(data["/plots/knee_flexion_deg/r"])
    np.testing.assert_allclose(knee, -np.degrees(q["q.knee_angle_r"].to_numpy()), rtol=1e-12)
    assert knee[250] == pytest.approx(-np.degrees(q["q.knee_angle_r"].iloc[250]), rel=1e-12)
    mass = model.total_mass  # the musculoskeletal model's summed segment masses
    hip_m = _scalars(data["/plots/hip_moment_Nm_per_kg/l"])
    np.testing.assert_allclose(hip_m, -frames["moments"]["net.hip_flexion_l"] / mass, rtol=1e-4)

    act = frames["muscles"]["activation.hamstrings_r"].to_numpy()
    np.testing.assert_array_equal(_scalars(data["/plots/activation/hamstrings/r"]), act)
    colors = np.array([c[0] for c in data["/walker/muscles/hamstrings_r"]
                      .column("LineStrips3D:colors").to_pylist()], np.uint32)
    a = np.clip(act, 0, 1)[:, None]
    rgb = np.rint((1 - a) * [40, 90, 255] + a * [255, 30, 30])  # blue -> red
    np.testing.assert_array_equal(colors, _packed(rgb))

    # a GRF arrow exactly when the foot is loaded, at the centre of pressure
    fy = frames["grf"]["fy.r"].to_numpy()
    arrows = data["/walker/grf/r"].column("Arrows3D:origins").to_pylist()
    assert [len(r) for r in arrows] == list((fy > 0).astype(int))
    k = int(np.flatnonzero(fy > 0)[10])
    assert arrows[k][0][0] == pytest.approx(frames["grf"]["cop_x.r"].iloc[k], abs=1e-5)

    labels = [r[0] for r in data["/walker/state/r"].column("Points3D:labels").to_pylist()]
    codes = frames["gait"]["leg_state.r"].to_numpy()
    names = ("ES", "MS", "PS", "S", "LP")
    assert labels == [f"r: {names[c]}" for c in codes]

    views = blueprint_views(rrd)
    assert ("3D", "/walker") in views and ("StateTimeline", "/gait_state") in views
    assert ("TimeSeries", "/plots/knee_flexion_deg") in views
    assert "FELL" not in read_rrd(rrd, static=True)["/status"].column(
        "TextDocument:text").to_pylist()[0][0]
    verify_rrd(rrd)


def _fall_time(path: Path) -> float:
    """The simulated time at the fall: steps done over the step rate (the file's own record)."""
    with h5py.File(path, "r") as fh:
        return float(fh.attrs["steps"]) / float(fh.attrs["step_hz"])


def test_fallen_scenario_records_the_fall(runs: dict[str, Path], tmp_path: Path) -> None:
    rrd = tmp_path / "fallen.rrd"
    info = record_scenario(runs["fallen"], rrd)
    t = read_simulation(runs["fallen"])["coordinates"].index.to_numpy()
    fell = f"FELL at t={_fall_time(runs['fallen']):.3f} s"
    assert fell in info["status"]
    static = read_rrd(rrd, static=True)
    assert fell in static["/status"].column("TextDocument:text").to_pylist()[0][0]
    data = read_rrd(rrd)
    marker = data["/walker/status"]
    assert _times(marker).tolist() == [_ns(t)[-1]]
    assert "FELL" in marker.column("Points3D:labels").to_pylist()[0][0]
    assert "FELL" in data["/events"].column("TextLog:text").to_pylist()[0][0]
    assert np.array_equal(_times(data["/walker/joints"]), _ns(t))
    # open loop has no state machine: code -1, drawn as unknown
    assert data["/walker/state/l"].column("Points3D:labels").to_pylist()[0] == ["l: ?"]
    verify_rrd(rrd)


# --------------------------------------------------------------------------------------------
# comparison


def test_comparison_overlays_gait_cycle_curves(runs: dict[str, Path], tmp_path: Path) -> None:
    rrd = tmp_path / "compare.rrd"
    info = record_comparison(runs["normal"], {"bfsh_weakness_mild": runs["bfsh"],
                                              "open_loop": runs["fallen"]}, rrd)
    assert info["fell"] == ["open_loop"]
    data = read_rrd(rrd)
    for name, path in (("normal", runs["normal"]), ("bfsh_weakness_mild", runs["bfsh"])):
        summary = gait_summary(path)
        assert summary["strides"] >= 1
        for key in ("knee_flexion_deg", "knee_moment_Nm_per_kg"):
            table = data[f"/curves/{key}/{name}"]
            assert table.column("gait_cycle_pct").to_pylist() == list(range(101))
            np.testing.assert_array_equal(_scalars(table), summary[key])
        assert f"/walkers/{name}/muscles/vasti_r" in data
    assert not any(e.startswith("/curves/") and e.endswith("/open_loop") for e in data)
    static = read_rrd(rrd, static=True)
    label = static["/walkers/open_loop/label"].column("Points3D:labels").to_pylist()[0][0]
    assert f"FELL at t={_fall_time(runs['fallen']):.3f} s" in label
    # side by side: each walker's pelvis held at its own x offset
    # (torso strip: head, pelvis origin, hip centre; row 0, strip 0, point 1, x)
    xs = [data[f"/walkers/{n}/segments/torso"].column("LineStrips3D:strips").to_pylist()
          [0][0][1][0] for n in ("normal", "bfsh_weakness_mild", "open_loop")]
    np.testing.assert_allclose(xs, [0.0, 1.5, 3.0], atol=1e-6)
    assert ("3D", "/walkers") in blueprint_views(rrd)
    verify_rrd(rrd)


# --------------------------------------------------------------------------------------------
# exo


def test_exo_recording(runs: dict[str, Path], tmp_path: Path) -> None:
    rrd = tmp_path / "exo.rrd"
    info = record_exo(runs["exo"], rrd)
    data = read_rrd(rrd)
    with h5py.File(runs["exo"]) as fh:
        n = int(fh.attrs["n_sets"])
        assert info["n_sets"] == n == 3
        for i in range(n):
            g = fh[f"set_{i}"]
            t, pct = g["time"][()], g["gait_cycle_pct"][()]
            for joint, col in (("hip", 0), ("knee", 1)):
                for entity, ds in (("angle/desired", "angle_desired"), ("angle/actual", "angle"),
                                   ("torque/desired", "torque_desired"),
                                   ("torque/commanded", "torque_commanded")):
                    table = data[f"/exo/set_{i}/{joint}/{entity}"]
                    assert np.array_equal(_times(table), _ns(t))
                    np.testing.assert_array_equal(_scalars(table), g[ds][:, col])
            window = _scalars(data[f"/exo/set_{i}/disturbance/window"])
            np.testing.assert_array_equal(window, ((pct >= 35.0) & (pct < 40.0)).astype(float))
            # the disturbance torque acts only inside the window
            assert not np.any(g["torque_disturbance"][:, 1][window == 0.0])
    assert ("TimeSeries", "/exo/set_2/knee/angle") in blueprint_views(rrd)
    verify_rrd(rrd)


def test_exo_recording_of_an_untracked_gait_states_why(runs: dict[str, Path],
                                                        tmp_path: Path) -> None:
    from kneeexo.exo.pipeline import exo_track_step

    files = {"out": tmp_path / "x.h5", "json_out": tmp_path / "x.json",
             "figure_stem": tmp_path / "x"}
    [metrics] = exo_track_step(runs["fallen"], ROOT / "config" / "exo.yaml", scenario="fallen",
                               **files)
    assert metrics["tracked"] is False
    rrd = tmp_path / "x.rrd"
    assert record_exo(files["out"], rrd)["n_sets"] == 0
    status = read_rrd(rrd, static=True)["/status"]
    assert "fallen: not tracked." in str(status.column("TextDocument:text").to_pylist())
    verify_rrd(rrd)


# --------------------------------------------------------------------------------------------
# rerun rrd verify, errors, CLI


def test_rrd_verify_checks_real_status(runs: dict[str, Path], tmp_path: Path) -> None:
    good = tmp_path / "good.rrd"
    record_scenario(runs["fallen"], good)
    exe = rerun_binary()
    assert subprocess.run([exe, "rrd", "verify", str(good)], capture_output=True).returncode == 0
    truncated = tmp_path / "truncated.rrd"
    truncated.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    proc = subprocess.run([exe, "rrd", "verify", str(truncated)], capture_output=True, text=True)
    assert proc.returncode != 0
    with pytest.raises(RecordingError, match="truncated.rrd"):
        verify_rrd(truncated)
    # not an RRD at all: the tool exits 0 and verifies "0 files"; verify_rrd must not pass it
    garbage = tmp_path / "garbage.rrd"
    garbage.write_text("not an rrd\n")
    proc = subprocess.run([exe, "rrd", "verify", str(garbage)], capture_output=True, text=True)
    assert "0 files verified" in proc.stdout + proc.stderr
    with pytest.raises(RecordingError, match="0 of 1 verified"):
        verify_rrd(garbage)
    with pytest.raises(RecordingError):
        read_rrd(garbage)


def test_clear_errors_on_bad_inputs(runs: dict[str, Path], tmp_path: Path) -> None:
    out = tmp_path / "x.rrd"
    with pytest.raises(FileNotFoundError, match="none.h5"):
        record_scenario(tmp_path / "none.h5", out)
    foreign = tmp_path / "foreign.h5"
    with h5py.File(foreign, "w") as fh:
        fh["x"] = np.arange(3)
    with pytest.raises(ResultFileError, match=r"foreign\.h5.*schema"):
        record_scenario(foreign, out)
    no_muscles = tmp_path / "no_muscles.h5"
    shutil.copy(runs["fallen"], no_muscles)
    with h5py.File(no_muscles, "a") as fh:
        del fh["muscles"]
    with pytest.raises(ResultFileError, match=r"no_muscles\.h5.*'muscles'"):
        record_scenario(no_muscles, out)
    with pytest.raises(ResultFileError, match="expected an 'exo' result"):
        record_exo(runs["fallen"], out)
    with pytest.raises(ResultFileError, match="expected a 'simulation' result"):
        record_scenario(runs["exo"], out)
    assert not out.exists() and list(tmp_path.glob(".*.tmp")) == []


def test_cli_record(runs: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "cli.rrd"
    assert main(["record", "scenario", str(runs["fallen"]), "--out", str(out)]) == 0
    line = capsys.readouterr().out.strip()
    assert line.startswith(f"{out}: ") and "written in" in line and line.endswith("MB")
    assert main(["record", "exo", str(runs["exo"]), "--out", str(tmp_path / "e.rrd")]) == 0
    assert main(["record", "compare", str(runs["normal"]), str(runs["fallen"]),
                 "--out", str(tmp_path / "c.rrd")]) == 0
    capsys.readouterr()
    assert main(["record", "exo", str(runs["fallen"]), "--out", str(tmp_path / "y.rrd")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("kneeexo: error: ") and "fallen.h5" in err and err.count("\n") == 1
    verify_rrd(out, tmp_path / "e.rrd", tmp_path / "c.rrd")
