"""`kneeexo export opensim` read back by OpenSim 4.6 itself (the `opensim` package).

Two short impaired gaits (0.5 s of the shipped normal controller on a contracture and on a
weakness scenario, through `kneeexo simulate` and `kneeexo export opensim`) are exported; each
test loads the files with OpenSim's own readers (`Model`, `TimeSeriesTable`, `Storage`,
`StatesTrajectory`, `ExternalForce`) and compares what OpenSim reads with the HDF5 file.

Tolerances. Numbers are written with 17 significant digits, which give back the same double,
so what is written as it is in the HDF5 file (time, translations, states, muscle quantities,
moments, forces) is compared exactly. Rotations are written in degrees: x * 180/pi, printed,
read and multiplied by pi/180 is x to a few units in the last place (relative 2**-52 per
operation, three operations): 1e-14 relative is a hundred times that and still sees a wrong
unit or a swapped column.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from kneeexo.cli import main
from kneeexo.config import validate_config
from kneeexo.io.opensim_files import (
    FILE_SUFFIXES,
    OpenSimExportError,
    export_opensim,
    source_model_file,
)
from kneeexo.model.skeleton import forward_kinematics
from kneeexo.scenarios import resolve_scenarios
from kneeexo.sim.output import read_simulation
from tests.conftest import opensim_quiet

osim = opensim_quiet()

ROOT = Path(__file__).resolve().parents[1]
PARAMS = ROOT / "config" / "params" / "normal_self.par"
SCENARIOS = ("gas_contracture_moderate", "hams_weakness_severe")  # lopt x 0.70, Fmax x 0.0625
DURATION_S = "0.5"
ROT_RTOL = 1e-14  # degrees and back (module docstring)
# kneeexo's forward kinematics and OpenSim's: the same joint transforms and SimmSplines of the
# knee, so round-off apart (measured: 1.8e-16 m over the contact spheres of 10 poses; the
# muscle paths at the ends of the same chains agree to 8e-16 m, tests/test_opensim_oracle.py);
# 1e-12 m leaves a thousand times that, and a wrong coordinate sign or unit moves a foot by cm.
POSITION_TOL_M = 1e-12


@pytest.fixture(scope="module")
def exported(tmp_path_factory) -> dict[str, tuple[Path, dict[str, Path]]]:
    """{scenario: (result.h5, {file kind: exported path})}, through the command line."""
    out = {}
    for name in SCENARIOS:
        tmp = tmp_path_factory.mktemp(name)
        h5 = tmp / f"{name}.h5"
        assert main(["simulate", "--scenario", name, "--params", str(PARAMS), "--duration",
                     DURATION_S, "--out", str(h5)]) == 0
        assert main(["export", "opensim", str(h5), "--out", str(tmp / "opensim")]) == 0
        paths = {k: tmp / "opensim" / f"{name}{s}" for k, s in FILE_SUFFIXES.items()}
        assert all(p.is_file() for p in paths.values())
        out[name] = (h5, paths)
    return out


def _h5(path: Path) -> dict:
    frames = read_simulation(path)
    with h5py.File(path) as fh:
        changes = json.loads(fh.attrs["muscle_changes"])
    return {"frames": frames, "changes": changes}


def _table(path: Path) -> tuple[np.ndarray, list[str], np.ndarray]:
    t = osim.TimeSeriesTable(str(path))
    return (np.array(t.getIndependentColumn()), list(t.getColumnLabels()),
            t.getMatrix().to_numpy())


def _model(path: Path):
    m = osim.Model(str(path))
    return m, m.initSystem()


@pytest.fixture(scope="module")
def contracture(exported):
    h5, paths = exported["gas_contracture_moderate"]
    m, s = _model(paths["model"])
    return {**_h5(h5), "paths": paths, "model": m, "state": s}


# --- the model ---------------------------------------------------------------------------------


@pytest.mark.parametrize("name", SCENARIOS)
def test_model_has_the_scenarios_muscle_parameters(exported, model, name):
    h5, paths = exported[name]
    changes = _h5(h5)["changes"]
    # the result's changes are the study's scenario's (kneeexo.scenarios, default config)
    study = {s.name: s for s in resolve_scenarios(validate_config({}, "defaults"),
                                                     model.muscle_names)}
    assert changes == study[name].changes
    impaired = model.with_muscle_changes(changes)
    theirs, _ = _model(paths["model"])
    source, _ = _model(source_model_file("ong2019"))
    assert theirs.getName() == name
    muscles = theirs.getMuscles()
    assert muscles.getSize() == model.nmus
    for i, mname in enumerate(model.muscle_names):
        mine, orig = muscles.get(mname), source.getMuscles().get(mname)
        # kneeexo's impaired values, exactly: the file's decimal is kneeexo's model file's,
        # times the same factor, written with 17 digits
        assert mine.getOptimalFiberLength() == impaired.arrays.mus_lopt[i]
        assert mine.getMaxIsometricForce() == impaired.arrays.mus_fmax[i]
        factors = changes.get(mname, {})
        for prop, get in (("optimal_fiber_length", "getOptimalFiberLength"),
                          ("max_isometric_force", "getMaxIsometricForce")):
            assert getattr(mine, get)() == getattr(orig, get)() * factors.get(prop, 1.0)
        for get in ("getTendonSlackLength", "getPennationAngleAtOptimalFiberLength",
                    "getMaxContractionVelocity"):  # the source model's (the next test: all)
            assert getattr(mine, get)() == getattr(orig, get)()
    changed = {(m, p) for m, ps in changes.items() for p, f in ps.items() if f < 1.0}
    expected = {"gas_contracture_moderate": {("gastroc_r", "optimal_fiber_length"),
                                              ("gastroc_l", "optimal_fiber_length")},
                "hams_weakness_severe": {("hamstrings_r", "max_isometric_force"),
                                         ("hamstrings_l", "max_isometric_force")}}
    assert changed == expected[name]


def test_model_text_is_the_source_but_for_the_changed_values(contracture):
    source = source_model_file("ong2019").read_bytes().decode().splitlines()
    mine = contracture["paths"]["model"].read_bytes().decode().splitlines()
    assert len(mine) == len(source) + 1  # the comment naming the change
    differ = [k for k, (a, b) in enumerate(zip(source, mine[:3] + mine[4:], strict=True)) if a != b]
    assert [source[k].strip() for k in differ] == (
        ['<Model name="20170320">'] + ["<optimal_fiber_length>0.051</optimal_fiber_length>"] * 2)
    assert "gastroc_r optimal_fiber_length 0.051 -> 0.0357" in mine[3]


# --- the motion --------------------------------------------------------------------------------


def test_motion_is_in_degrees_with_the_models_coordinate_names(contracture):
    m, s = contracture["model"], contracture["state"]
    q = contracture["frames"]["coordinates"]
    time, labels, data = _table(contracture["paths"]["motion"])
    table = osim.TimeSeriesTable(str(contracture["paths"]["motion"]))
    assert table.getTableMetaDataAsString("inDegrees") == "yes"
    coords = m.getCoordinateSet()
    assert labels == [coords.get(k).getName() for k in range(coords.getSize())]
    np.testing.assert_array_equal(time, q.index.to_numpy())
    for j, name in enumerate(labels):
        c = coords.get(name)
        rotational = c.getMotionType() == osim.Coordinate.Rotational
        if name not in q.columns.str.removeprefix("q.").tolist():
            # the locked lumbar joint kneeexo welds: its default, in degrees
            assert c.getLocked(s) and name == "lumbar_extension"
            np.testing.assert_allclose(data[:, j], math.degrees(c.getDefaultValue()),
                                       rtol=ROT_RTOL)
            continue
        assert q.attrs["units"][f"q.{name}"] == ("rad" if rotational else "m")
        ref = q[f"q.{name}"].to_numpy()
        if rotational:
            np.testing.assert_allclose(np.radians(data[:, j]), ref, rtol=ROT_RTOL, atol=1e-300)
            assert np.ptp(ref) > 0.01  # a coordinate that moves (else the test sees nothing)
        else:
            np.testing.assert_array_equal(data[:, j], ref)


def test_motion_converts_to_the_hdf5_radians_as_the_gui_does(contracture):
    """Storage + the model's degrees-to-radians conversion: what the GUI's motion loader and
    OpenSim's tools do with a .mot."""
    m = contracture["model"]
    q = contracture["frames"]["coordinates"]
    sto = osim.Storage(str(contracture["paths"]["motion"]))
    assert sto.isInDegrees() and sto.getSize() == len(q)
    m.getSimbodyEngine().convertDegreesToRadians(sto)
    for name in (c.removeprefix("q.") for c in q.columns if c.startswith("q.")):
        col = osim.ArrayDouble()
        sto.getDataColumn(name, col)
        got = np.array([col.get(k) for k in range(col.getSize())])
        np.testing.assert_allclose(got, q[f"q.{name}"].to_numpy(), rtol=ROT_RTOL, atol=1e-300)


def test_motion_poses_the_feet_where_kneeexo_has_them(contracture, model):
    """The .mot's pose in OpenSim's model puts every contact sphere centre where kneeexo's
    forward kinematics of the HDF5 coordinates puts it (x, y; kneeexo is planar)."""
    m, s = contracture["model"], contracture["state"]
    time, labels, data = _table(contracture["paths"]["motion"])
    q_h5 = contracture["frames"]["coordinates"][[f"q.{n}" for n in model.coordinate_names]]
    coords = m.getCoordinateSet()
    a = model.arrays
    worst = 0.0
    for row in range(0, len(time), 5):
        for j, name in enumerate(labels):
            c = coords.get(name)
            rotational = c.getMotionType() == osim.Coordinate.Rotational
            if not c.getLocked(s):
                c.setValue(s, math.radians(data[row, j]) if rotational else data[row, j], False)
        m.realizePosition(s)
        fk = forward_kinematics(a, q_h5.iloc[row].to_numpy())
        for k, name in enumerate(model.sphere_names):
            base, side = name.rsplit("_", 1)
            sphere = m.getContactGeometrySet().get(f"{side}_{base}")
            p = sphere.getFrame().findStationLocationInGround(s, sphere.get_location())
            seg = a.sph_seg[k]
            (cs, sn), org = fk.seg_cs[seg], fk.seg_org[seg]
            x, y = a.sph_pos[k]
            mine = org + np.array([cs * x - sn * y, sn * x + cs * y])
            worst = max(worst, abs(p.get(0) - mine[0]), abs(p.get(1) - mine[1]))
    assert worst <= POSITION_TOL_M, worst


# --- the Storage files -------------------------------------------------------------------------


def test_states_make_opensim_states_of_the_hdf5_values(contracture):
    m = contracture["model"]
    frames = contracture["frames"]
    q, mus = frames["coordinates"], frames["muscles"]
    table = osim.TimeSeriesTable(str(contracture["paths"]["states"]))
    assert table.getTableMetaDataAsString("inDegrees") == "no"
    traj = osim.StatesTrajectory.createFromStatesTable(m, table)  # needs every state
    assert traj.getSize() == len(q)
    coords, muscles = m.getCoordinateSet(), m.getMuscles()
    for row in (0, len(q) // 2, len(q) - 1):
        s = traj.get(row)
        assert s.getTime() == q.index[row]
        m.realizeDynamics(s)  # what the muscles' getters read
        for col in q.columns:
            kind, name = col.split(".")
            if kind in ("q", "qd"):
                c = coords.get(name)
                got = c.getValue(s) if kind == "q" else c.getSpeedValue(s)
                assert got == q[col].iloc[row], col
        for k in range(muscles.getSize()):
            mu = muscles.get(k)
            name = mu.getName()
            assert mu.getActivation(s) == mus[f"activation.{name}"].iloc[row]
            assert mu.getFiberLength(s) == mus[f"fiber_length.{name}"].iloc[row]


def test_muscles_columns_are_opensim_muscle_outputs_with_the_hdf5_values(contracture):
    m = contracture["model"]
    mus = contracture["frames"]["muscles"]
    time, labels, data = _table(contracture["paths"]["muscles"])
    np.testing.assert_array_equal(time, mus.index.to_numpy())
    seen = set()
    for j, label in enumerate(labels):
        path, output = label.split("|")
        muscle = osim.Muscle.safeDownCast(m.getComponent(path))
        assert muscle is not None and output in list(muscle.getOutputNames()), label
        np.testing.assert_array_equal(data[:, j], mus[f"{output}.{muscle.getName()}"].to_numpy())
        seen.add(output)
    assert seen == {"excitation", "activation", "fiber_length", "fiber_velocity", "tendon_force"}
    assert len(labels) == 5 * m.getMuscles().getSize()


@pytest.mark.parametrize("kind, part", [("muscle_moments", "tau_muscle"),
                                        ("ligament_moments", "tau_ligament")])
def test_moments_are_named_as_inverse_dynamics_names_them(contracture, kind, part):
    m = contracture["model"]
    moments = contracture["frames"]["moments"]
    time, labels, data = _table(contracture["paths"][kind])
    np.testing.assert_array_equal(time, moments.index.to_numpy())
    coords = m.getCoordinateSet()
    names = [c.removeprefix(f"{part}.") for c in moments.columns if c.startswith(f"{part}.")]
    expected = [f"{n}_moment" if coords.get(n).getMotionType() == osim.Coordinate.Rotational
                else f"{n}_force" for n in names]
    assert labels == expected
    for j, name in enumerate(names):
        np.testing.assert_array_equal(data[:, j], moments[f"{part}.{name}"].to_numpy())
    if kind == "muscle_moments":
        assert np.abs(data).max() > 1.0  # the muscles load the joints (the limits may not)


def test_grf_loads_as_opensim_external_forces(contracture):
    """ExternalForce reads the columns by its identifiers (ground_force_r_v + x, y, z ...);
    at the samples its interpolating spline (GCV, zero error variance) gives the samples back
    to its round-off: measured 3.4e-13 N at forces of 700 N, and 1e-10 leaves 300 times that."""
    m = osim.Model(str(contracture["paths"]["model"]))
    grf = contracture["frames"]["grf"]
    sto = osim.Storage(str(contracture["paths"]["grf"]))
    for leg, body in (("r", "calcn_r"), ("l", "calcn_l")):
        ef = osim.ExternalForce(sto, f"ground_force_{leg}_v", f"ground_force_{leg}_p",
                                f"ground_torque_{leg}_", body, "ground", "ground")
        ef.setName(f"grf_{leg}")
        m.addForce(ef)
    m.initSystem()
    loaded = 0
    for leg in "rl":
        ef = osim.ExternalForce.safeDownCast(m.getForceSet().get(f"grf_{leg}"))
        for t in grf.index[1:-1]:
            f, p = ef.getForceAtTime(t), ef.getPointAtTime(t)
            fx, fy, cop = (grf[f"{k}.{leg}"].loc[t] for k in ("fx", "fy", "cop_x"))
            assert (f.get(0), f.get(1), f.get(2)) == pytest.approx((fx, fy, 0.0), abs=1e-10)
            assert (p.get(0), p.get(1), p.get(2)) == pytest.approx((cop, 0.0, 0.0), abs=1e-10)
            loaded += fy > 0
    assert loaded > 10  # the feet carry the body over the samples compared


# --- use and errors ----------------------------------------------------------------------------


def test_export_needs_no_opensim(exported, tmp_path):
    """The exporter is plain XML and text: it runs where `import opensim` fails."""
    h5, paths = exported["hams_weakness_severe"]
    code = ("import sys; sys.modules['opensim'] = None\n"
            "from kneeexo.io.opensim_files import export_opensim\n"
            f"export_opensim({str(h5)!r}, {str(tmp_path)!r})\n"
            "assert 'opensim' not in [m for m in sys.modules if sys.modules[m] is not None]")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    for path in paths.values():  # the same bytes as the command wrote
        assert (tmp_path / path.name).read_bytes() == path.read_bytes()


def test_clear_errors(exported, tmp_path, capsys):
    h5, _ = exported["gas_contracture_moderate"]
    # a source model with another muscle set: both names in the message, nothing written
    text = source_model_file("ong2019").read_text()
    other = tmp_path / "other.osim"
    other.write_text(text.replace('name="tib_ant_l"', 'name="tibialis_l"'))
    with pytest.raises(OpenSimExportError, match=r"muscles differ .*tibialis_l.*tib_ant_l"):
        export_opensim(h5, tmp_path / "out", source=other)
    assert not (tmp_path / "out").exists()
    # a scenario that changes a muscle the model does not have
    bad = tmp_path / "bad.h5"
    bad.write_bytes(h5.read_bytes())
    with h5py.File(bad, "a") as fh:
        fh.attrs["muscle_changes"] = json.dumps({"quads_r": {"max_isometric_force": 0.5}})
    with pytest.raises(OpenSimExportError, match=r"muscle_changes\.quads_r: no such muscle"):
        export_opensim(bad, tmp_path / "out2")
    assert not (tmp_path / "out2").exists()  # checked before the first file is written
    # not a simulation result: the command says so in one line
    exo = tmp_path / "noexo.h5"
    with h5py.File(h5) as src, h5py.File(exo, "w") as dst:
        for k, v in src.attrs.items():
            dst.attrs[k] = v
    assert main(["export", "opensim", str(exo), "--out", str(tmp_path / "out3")]) == 2
    err = capsys.readouterr().err
    assert "no 2-D dataset 'coordinates/q'" in err and str(exo) in err
    assert main(["export", "opensim", str(h5), "--out", str(tmp_path / "o"), "--source",
                 str(tmp_path / "missing.osim")]) == 2
    assert "missing.osim: OpenSim model file not found" in capsys.readouterr().err
