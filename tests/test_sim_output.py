"""Tests of kneeexo.sim.output: simulation HDF5 files (write, read back, provenance, atomic)."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pytest

from kneeexo.control.arrays import constant
from kneeexo.io import ResultFileError, read_attrs, write_result
from kneeexo.sim.output import (
    GROUPS,
    MOMENT_SIGN_CONVENTION,
    model_hash,
    read_simulation,
    write_simulation,
)
from kneeexo.sim.run import simulate

CONFIG = {"simulation": {"duration_s": 0.2}, "seed": 7}


@pytest.fixture(scope="module")
def result(model):
    return simulate(model, constant(model.nmus, 0.05), duration_s=0.2, fall_height_fraction=0)


@pytest.fixture(scope="module")
def written(tmp_path_factory, model, result) -> Path:
    path = tmp_path_factory.mktemp("sim") / "drop.h5"
    write_simulation(path, model, result, CONFIG, 7, ["kneeexo", "simulate", "--out", "x.h5"])
    return path


def test_every_group_is_written_with_units_and_descriptions(written: Path) -> None:
    with h5py.File(written, "r") as fh:
        assert sorted(fh) == sorted(GROUPS)
        for group in GROUPS:
            assert "time" in fh[group]
            for name, ds in fh[group].items():
                assert ds.attrs["unit"], f"{group}/{name}"
                assert ds.attrs["description"], f"{group}/{name}"
                if ds.ndim == 2:
                    assert len(ds.attrs["columns"]) == ds.shape[1]
        assert fh["moments/net"].attrs["sign_convention"] == MOMENT_SIGN_CONVENTION


def test_round_trip_values(written: Path, model, result) -> None:
    rec = result.recording
    frames = read_simulation(written)
    assert sorted(frames) == sorted(GROUPS)
    assert result.status == 0 and len(rec.time) > 10

    coords = frames["coordinates"]
    np.testing.assert_array_equal(coords.index.to_numpy(), rec.time)
    knee = model.coordinate_names.index("knee_angle_r")
    np.testing.assert_array_equal(coords["q.knee_angle_r"].to_numpy(), rec.q[:, knee])
    np.testing.assert_array_equal(coords["qd.pelvis_ty"].to_numpy(), rec.qd[:, 1])

    muscles = frames["muscles"]
    ham = model.muscle_index("hamstrings_r")
    np.testing.assert_array_equal(muscles["tendon_force.hamstrings_r"], rec.tendon_force[:, ham])
    np.testing.assert_allclose(muscles["excitation.vasti_l"], 0.05)

    moments = frames["moments"]
    np.testing.assert_allclose(
        moments["net.knee_angle_r"],
        rec.tau_muscle[:, knee] + rec.tau_ligament[:, knee],
    )
    np.testing.assert_array_equal(frames["grf"]["fy.l"], rec.grf[:, 1, 1])
    np.testing.assert_array_equal(frames["grf"]["cop_x.r"], rec.grf[:, 0, 2])
    assert frames["gait"]["leg_state.r"].dtype.kind == "i"
    np.testing.assert_array_equal(frames["com"]["velocity.x"], rec.com[:, 2])
    np.testing.assert_array_equal(frames["head_acc"]["acceleration.y"], rec.head_acc[:, 1])


def test_units_per_column(written: Path) -> None:
    frames = read_simulation(written)
    units = frames["coordinates"].attrs["units"]
    assert units["q.pelvis_tx"] == "m" and units["q.knee_angle_r"] == "rad"
    assert units["qd.pelvis_ty"] == "m/s" and units["qdd.hip_flexion_l"] == "rad/s^2"
    moment_units = frames["moments"].attrs["units"]
    assert (
        moment_units["net.pelvis_ty"] == "N" and moment_units["tau_muscle.ankle_angle_l"] == "N*m"
    )
    assert frames["muscles"].attrs["units"]["tendon_force.soleus_r"] == "N"
    assert frames["grf"].attrs["units"]["cop_x.l"] == "m"


def test_root_attributes_and_provenance(written: Path, model, result) -> None:
    attrs = read_attrs(written)
    assert attrs["kind"] == "simulation"
    assert attrs["status"] == 0 and attrs["status_name"] == "completed"
    assert attrs["steps"] == result.steps == 480
    assert attrs["step_hz"] == 2400
    assert attrs["simulated_s"] == pytest.approx(0.2)
    assert attrs["duration_s"] == pytest.approx(0.2)
    assert attrs["model_name"] == model.name
    assert attrs["model_hash"] == model_hash(model)
    weak = model.with_muscle_changes({"gastroc_r": {"max_isometric_force": 0.5}})
    assert model_hash(weak) != model_hash(model)
    assert attrs["total_mass_kg"] == pytest.approx(model.total_mass)
    assert attrs["muscle_names"] == model.muscle_names
    # provenance
    assert attrs["config"] == CONFIG
    assert attrs["seed"] == 7
    assert attrs["command"] == ["kneeexo", "simulate", "--out", "x.h5"]
    for key in ("kneeexo_version", "git_revision", "python_version", "created_utc", "packages"):
        assert key in attrs
    assert "numpy" in attrs["packages"]


def test_failed_write_leaves_target_untouched(tmp_path: Path, model, result, monkeypatch) -> None:
    path = tmp_path / "sim.h5"
    write_simulation(path, model, result, None, None, None)
    before = path.read_bytes()

    calls = {"n": 0}
    original = h5py.Group.create_dataset

    def failing(self, *args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 5:  # part of the file is already written
            raise OSError("disk full (simulated)")
        return original(self, *args, **kwargs)

    monkeypatch.setattr(h5py.Group, "create_dataset", failing)
    with pytest.raises(OSError, match="simulated"):
        write_simulation(path, model, result, CONFIG, 1, None)
    assert calls["n"] == 5
    assert path.read_bytes() == before
    assert list(tmp_path.iterdir()) == [path]  # no temporary file left behind

    monkeypatch.undo()
    fresh = tmp_path / "fresh.h5"
    monkeypatch.setattr(h5py.Group, "create_dataset", failing)
    calls["n"] = 0
    with pytest.raises(OSError):
        write_simulation(fresh, model, result, None, None, None)
    assert not fresh.exists()


def test_read_simulation_refuses_other_kinds(tmp_path: Path) -> None:
    path = tmp_path / "exo.h5"
    t = np.arange(3.0)
    write_result(path, "exo", {"g": {"time": (t, {"unit": "s", "description": "t"})}}, {}, {})
    with pytest.raises(ResultFileError, match="expected a 'simulation' result"):
        read_simulation(path)
