"""Tests of kneeexo.scenarios (the impairment matrix) and `kneeexo scenarios`."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from kneeexo.cli import main
from kneeexo.config import load_config
from kneeexo.model.spec import default_model_path, load_model
from kneeexo.scenarios import (
    Scenario,
    ScenarioError,
    apply,
    describe,
    parent_of,
    resolve_scenarios,
)

REPO = Path(__file__).resolve().parents[1]

NAMES = ["normal"] + [
    f"{m}_{imp}_{sev}"
    for m in ("hams", "gas", "bfsh")
    for imp in ("contracture", "weakness")
    for sev in ("mild", "moderate", "severe")
]

# Arrays that a change of optimal fiber length touches (primary + derived).
LOPT_ARRAYS = {"mus_lopt", "mus_width", "mus_inv_lopt", "mus_inv_vscale", "mus_lm_min",
               "mus_lm_max"}


@pytest.fixture(scope="module")
def model():
    return load_model(default_model_path())


@pytest.fixture(scope="module")
def scenarios(model) -> dict[str, Scenario]:
    cfg = load_config(REPO / "config" / "config.yaml")
    return {s.name: s for s in resolve_scenarios(cfg, model.muscle_names)}


def _differences(a, b) -> dict[str, np.ndarray]:
    """{array name: indices (flat) where the two models' arrays differ}."""
    out = {}
    for name in a.arrays._fields:
        x, y = np.asarray(getattr(a.arrays, name)), np.asarray(getattr(b.arrays, name))
        diff = np.flatnonzero(x != y) if x.shape else np.flatnonzero([x != y])
        if diff.size:
            out[name] = diff
    return out


def _error(cfg: dict, model, source: str = "cfg.yaml") -> str:
    with pytest.raises(ScenarioError) as info:
        resolve_scenarios(cfg, model.muscle_names, source)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(f"{source}: scenarios.")
    return message


# --------------------------------------------------------------------------------------------
# the matrix


def test_nineteen_scenarios_with_stable_names_and_order(model, scenarios) -> None:
    assert list(scenarios) == NAMES
    assert [s.name for s in resolve_scenarios({}, model.muscle_names)] == NAMES  # bare dict
    s = scenarios["gas_contracture_moderate"]
    assert (s.muscle, s.impairment, s.severity) == ("gastroc", "contracture", "moderate")


def test_normal_has_no_changes(model, scenarios) -> None:
    normal = scenarios["normal"]
    assert normal.changes == {} and normal.muscle is None
    assert _differences(model, apply(model, normal)) == {}
    assert describe(normal, model) == "normal: no changes"


def test_contracture_scales_lopt_of_both_legs_and_nothing_else(model, scenarios) -> None:
    s = scenarios["gas_contracture_moderate"]
    assert s.changes == {"gastroc_r": {"optimal_fiber_length": 0.70},
                         "gastroc_l": {"optimal_fiber_length": 0.70}}
    after = apply(model, s)
    idx = sorted(model.muscle_index(n) for n in ("gastroc_r", "gastroc_l"))
    diffs = _differences(model, after)
    assert set(diffs) <= LOPT_ARRAYS and {"mus_lopt", "mus_width"} <= set(diffs)
    for name, where in diffs.items():
        assert sorted(where) == idx, name
    np.testing.assert_allclose(after.arrays.mus_lopt[idx], 0.70 * model.arrays.mus_lopt[idx])
    np.testing.assert_array_equal(after.arrays.mus_lts, model.arrays.mus_lts)  # tendon slack
    line = describe(s, model)
    assert line.startswith("gas_contracture_moderate: gastroc_r optimal_fiber_length 0.051 -> "
                           "0.0357 m; gastroc_l ")
    assert "\n" not in line


def test_weakness_scales_fmax_only(model, scenarios) -> None:
    s = scenarios["hams_weakness_severe"]
    after = apply(model, s)
    idx = sorted(model.muscle_index(n) for n in ("hamstrings_r", "hamstrings_l"))
    diffs = _differences(model, after)
    assert set(diffs) == {"mus_fmax"} and sorted(diffs["mus_fmax"]) == idx
    np.testing.assert_allclose(after.arrays.mus_fmax[idx], 0.0625 * model.arrays.mus_fmax[idx])
    np.testing.assert_array_equal(after.arrays.mus_lts, model.arrays.mus_lts)
    assert " max_isometric_force " in describe(s, model) and describe(s, model).endswith(" N")


def test_unilateral_changes_only_the_right_leg(model) -> None:
    found = resolve_scenarios({"scenarios": {"sides": "r"}}, model.muscle_names)
    assert [s.name for s in found] == NAMES
    for s in found[1:]:
        assert list(s.changes) == [f"{s.muscle}_r"]
    diffs = _differences(model, apply(model, found[NAMES.index("bfsh_weakness_mild")]))
    assert sorted(diffs["mus_fmax"]) == [model.muscle_index("bifemsh_r")]


def test_parents_without_and_with_chain(model, scenarios) -> None:
    assert {parent_of(s) for s in list(scenarios.values())[1:]} == {"normal"}
    with pytest.raises(ValueError, match="normal: has no parent"):
        parent_of(scenarios["normal"])
    chained = {s.name: s for s in resolve_scenarios({"scenarios": {"chain": True}},
                                                    model.muscle_names)}
    assert parent_of(chained["gas_weakness_mild"]) == "normal"
    assert parent_of(chained["gas_weakness_moderate"]) == "gas_weakness_mild"
    assert parent_of(chained["gas_weakness_severe"]) == "gas_weakness_moderate"
    assert parent_of(chained["bfsh_contracture_severe"]) == "bfsh_contracture_moderate"


def test_other_muscles_use_their_base_name(model) -> None:
    found = resolve_scenarios({"scenarios": {"muscles": ["soleus"]}}, model.muscle_names)
    assert [s.name for s in found][:2] == ["normal", "soleus_contracture_mild"]
    assert len(found) == 7


# --------------------------------------------------------------------------------------------
# errors


def test_unknown_muscle(model) -> None:
    message = _error({"scenarios": {"muscles": ["gastroc", "quads"]}}, model)
    assert message.startswith("cfg.yaml: scenarios.muscles[1]: unknown muscle 'quads'; accepted:")
    assert "hamstrings" in message and "gastroc" in message and "_r" not in message


def test_unknown_severity(model) -> None:
    message = _error({"scenarios": {"weakness": {"factors": {"extreme": 0.01}}}}, model)
    assert message == ("cfg.yaml: scenarios.weakness.factors.extreme: unknown severity; "
                       "accepted: mild, moderate, severe")


@pytest.mark.parametrize("factor", [0, 0.0, -0.5, 1.5, float("nan"), True, "0.5"])
def test_factor_outside_zero_one(model, factor) -> None:
    message = _error({"scenarios": {"contracture": {"factors": {"moderate": factor}}}}, model)
    assert message.startswith("cfg.yaml: scenarios.contracture.factors.moderate: ")
    assert message.endswith("accepted: number > 0 and <= 1 (impairments reduce a parameter)")


def test_factor_one_is_accepted(model) -> None:
    found = resolve_scenarios({"scenarios": {"weakness": {"factors": {"mild": 1}}}},
                              model.muscle_names)
    assert found[NAMES.index("gas_weakness_mild")].changes["gastroc_l"] == {
        "max_isometric_force": 1.0}


def test_duplicate_names(model) -> None:
    message = _error({"scenarios": {"muscles": ["gastroc", "gastroc"]}}, model)
    assert "scenario name 'gas_contracture_mild' occurs twice" in message


@pytest.mark.parametrize(
    ("section", "key"),
    [
        ({"sides": "both_legs"}, "scenarios.sides"),
        ({"starts": 0}, "scenarios.starts"),
        ({"normal_starts": 1.5}, "scenarios.normal_starts"),
        ({"chain": "yes"}, "scenarios.chain"),
        ({"contracture": {"parameter": "tendon_slack_length"}}, "scenarios.contracture.parameter"),
        ({"stiffness": {}}, "scenarios.stiffness"),
        ({"muscles": []}, "scenarios.muscles"),
    ],
)
def test_other_errors_name_the_key(model, section, key) -> None:
    assert _error({"scenarios": section}, model).startswith(f"cfg.yaml: {key}: ")


def test_schema_refuses_a_bad_factor_in_a_config_file(tmp_path: Path) -> None:
    from kneeexo.config import ConfigError

    path = tmp_path / "cfg.yaml"
    path.write_text("scenarios:\n  weakness:\n    factors: {mild: 0}\n")
    with pytest.raises(ConfigError, match=r"scenarios\.weakness\.factors\.mild: .*"
                                          r"accepted: number > 0 and <= 1$"):
        load_config(path)


# --------------------------------------------------------------------------------------------
# the command


def test_cli_names(capsys) -> None:
    assert main(["scenarios", "--names"]) == 0
    assert capsys.readouterr().out.splitlines() == NAMES


def test_cli_lists_descriptions(capsys) -> None:
    config = str(REPO / "config" / "config.yaml")
    assert main(["scenarios", "--config", config, "--dry-run"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 19 and lines[0] == "normal: no changes"
    assert lines[NAMES.index("gas_contracture_moderate")].startswith(
        "gas_contracture_moderate: gastroc_r optimal_fiber_length 0.051 -> 0.0357 m")


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("scenarios:\n  muscles: [quads]\n", "scenarios.muscles[0]: unknown muscle 'quads'"),
        ("scenarios:\n  weakness:\n    factors: {mild: 0}\n", "scenarios.weakness.factors.mild"),
    ],
)
def test_cli_error_is_one_line_exit_2(tmp_path: Path, capsys, text: str, expected: str) -> None:
    path = tmp_path / "cfg.yaml"
    path.write_text(text)
    assert main(["scenarios", "--config", str(path), "--names"]) == 2
    captured = capsys.readouterr()
    lines = captured.err.splitlines()
    assert len(lines) == 1 and "Traceback" not in captured.err
    assert lines[0].startswith(f"kneeexo: error: {path}: {expected}")
    assert captured.out == ""


def test_an_impaired_scenario_optimizes_from_the_normal_gait_with_its_change_locked(tmp_path):
    import json

    import yaml

    from kneeexo.cli import main
    from kneeexo.io import read_attrs

    # the quick profile's budgets with every muscle's scenarios (the profile keeps one muscle)
    quick = yaml.safe_load((REPO / "config" / "quick.yaml").read_text())
    quick["scenarios"].pop("muscles")
    config = tmp_path / "quick_all_muscles.yaml"
    config.write_text(yaml.safe_dump(quick))
    out = tmp_path / "gas"
    assert main(["optimize", "--scenario", "gas_weakness_severe", "--config",
                 str(config), "--generations", "1", "--workers", "1", "--duration",
                 "1", "--out", str(out)]) == 0
    attrs = read_attrs(out / "result.h5")
    assert attrs["scenario"] == "gas_weakness_severe"
    # the same seed as the pipeline's optimization of this scenario; the config keeps its own
    from kneeexo.scenarios import scenario_seed

    assert attrs["seed"] == scenario_seed(attrs["config"]["seed"], "gas_weakness_severe", 1)
    assert attrs["seed"] != attrs["config"]["seed"]
    changes = json.loads(attrs["muscle_changes"])
    assert changes == {"gastroc_r": {"max_isometric_force": 0.0625},
                       "gastroc_l": {"max_isometric_force": 0.0625}}
    # the impairment is not a free parameter: the parameter file has the normal names only
    names = [ln.split()[0] for ln in (out / "best.par").read_text().splitlines()
             if ln and not ln.startswith("#")]
    assert not any("max_isometric_force" in n or "gastroc_" in n for n in names)
    sim = tmp_path / "gas.h5"
    assert main(["simulate", "--scenario", "gas_weakness_severe", "--params",
                 str(out / "best.par"), "--duration", "1", "--out", str(sim)]) == 0
    # both files carry the impaired model's hash, which differs from the normal model's
    from kneeexo.model.spec import default_model_path, load_model
    from kneeexo.sim.output import model_hash

    assert read_attrs(sim)["model_hash"] == attrs["model_hash"]
    assert attrs["model_hash"] != model_hash(load_model(default_model_path()))


def test_unknown_scenario_is_a_one_line_error(capsys):
    from kneeexo.cli import main

    assert main(["optimize", "--scenario", "gas_weak", "--out", "/tmp/never"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "unknown scenario 'gas_weak'" in err[0] and "normal" in err[0]
