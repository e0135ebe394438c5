"""Tests of kneeexo.config: schema, defaults, overrides and one-line error messages."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
import yaml

from kneeexo.config import ConfigError, deep_merge, load_config, schema_path, validate_config

REPO = Path(__file__).resolve().parents[1]
DEFAULT_CONFIG = REPO / "config" / "config.yaml"

DEFAULTS = {
    "model": {"file": "config/model/ong2019.yaml"},
    "simulation": {
        "duration_s": 10.0,
        "step_hz": 2400,
        "record_hz": 100,
        "fall_height_fraction": 0.85,
    },
    "seed": 20261213,
    "results_dir": "results",
    "optimization": {
        "controller": "config/controller/ong2019.yaml",
        "init": "config/controller/ong2019_dr_best.par",
        "duration_s": 10.0,
        "sigma0": 0.3,
        "popsize": 0,
        "max_generations": 500,
        "plateau_generations": 100,
        "plateau_tol": 0.001,
        "plateau_sigma": 0.5,
        "workers": 2,
        "engine": "population",
        "initial_load": 0.5,
    },
    "bench": {"duration_s": 10.0, "repeats": 5, "warmup": 1},
    "scenarios": {
        "muscles": ["hamstrings", "gastroc", "bifemsh"],
        "sides": "both",
        "contracture": {
            "parameter": "optimal_fiber_length",
            "factors": {"mild": 0.85, "moderate": 0.70, "severe": 0.55},
        },
        "weakness": {
            "parameter": "max_isometric_force",
            "factors": {"mild": 0.25, "moderate": 0.125, "severe": 0.0625},
        },
        "starts": 4,
        "normal_starts": 4,
        "chain": False,
        "sigma0": 0.1,
        "wide_sigma0": 0.2,
        "explore_after": 50,
        "explore_sigma0": 0.3,
        "max_generations": 5000,
    },
    "sensitivity": {
        "knee_angle_deg": [2.0, 5.0, 10.0],
        "knee_moment_Nm_per_kg": [0.04, 0.10, 0.20],
        "speed_pct": [4.0, 8.0, 20.0],
        "phase_windows": "normal",
        "robust_tolerance": 0.05,
        "robust_share": 0.75,
    },
    "exo_loop": {
        "scenarios": [], "law": "pd_ff", "transparent": True, "joints": "knee",
        "sides": "both", "torque_limit_Nm": 14.0, "bandwidth_hz": 16.0,
        "mass": {"thigh_kg": 1.0, "thigh_com_m": [0.0, -0.30], "shank_kg": 0.4,
                 "shank_com_m": [0.0, -0.10]},
        "sigma0": 0.1, "max_generations": 300, "plateau_generations": 50,
        "plateau_tol": 0.001,
        "grid": {"enabled": False, "B_d_Nm_s_per_rad": [1.0, 10.0, 100.0],
                 "K_d_Nm_per_rad": [50.0, 500.0, 5000.0]},
    },
}


def _write(tmp_path: Path, text: str, name: str = "cfg.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _error(path: Path, overrides: dict | None = None) -> str:
    with pytest.raises(ConfigError) as info:
        load_config(path, overrides)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(f"{path}")
    return message


# --------------------------------------------------------------------------------------------
# the schema itself


def test_the_schema_has_one_copy() -> None:
    copies = sorted(p.relative_to(REPO).as_posix() for p in REPO.rglob("config.schema.yaml")
                    if ".venv" not in p.parts and "build" not in p.parts)
    assert copies == [schema_path().relative_to(REPO).as_posix()]


def _walk(schema: dict, where: str = ""):
    yield where, schema
    for name, sub in schema.get("properties", {}).items():
        yield from _walk(sub, f"{where}.{name}" if where else name)


def test_every_property_has_description_and_default_and_objects_are_closed() -> None:
    schema = yaml.safe_load(schema_path().read_text())
    assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    for where, sub in _walk(schema):
        if where:
            assert sub.get("description"), f"{where} has no description"
            assert "default" in sub, f"{where} has no default"
        if sub.get("type") == "object":
            assert sub.get("additionalProperties") is False, f"{where or 'root'} is open"


def _descriptions(node: object):
    if isinstance(node, dict):
        if isinstance(node.get("description"), str):
            yield node["description"]
        for value in node.values():
            yield from _descriptions(value)
    elif isinstance(node, list):
        for value in node:
            yield from _descriptions(value)


# Words and units of a measured result (a timing, a count of generations that a run took):
# such numbers go stale with the model and the engine, and belong in docs/.
MEASURED = re.compile(r"\b(measured|took|per generation|generations in)\b|"
                      r"\d\s*(s|ms|us|min|h)\s+(per|of|on)\b", re.IGNORECASE)


def test_the_pattern_of_a_measured_result() -> None:
    assert MEASURED.search("about 0.6 s per generation on 2 cores")
    assert MEASURED.search("which took 106 to 3109 generations in the measured studies")
    assert not MEASURED.search("Simulated time of one run in seconds.")


def test_schema_descriptions_hold_no_measured_results() -> None:
    schemas = sorted(schema_path().parent.glob("*.schema.yaml"))
    assert {"config.schema.yaml", "exo.schema.yaml"} <= {p.name for p in schemas}
    for path in schemas:
        texts = list(_descriptions(yaml.safe_load(path.read_text(encoding="utf-8"))))
        assert len(texts) > 20, path
        stale = [t for t in texts if MEASURED.search(t)]
        assert not stale, f"{path.name}: measured results belong in docs/: {stale}"


def test_default_config_file_is_valid_and_equals_the_schema_defaults() -> None:
    assert load_config(DEFAULT_CONFIG) == DEFAULTS
    assert yaml.safe_load(DEFAULT_CONFIG.read_text()) == DEFAULTS


def test_shipped_profiles_are_valid_overlays_of_the_default_config() -> None:
    # the quick, short and converging profiles: `snakemake --configfile` merges them over it
    for name in ("quick.yaml", "short.yaml", "converge.yaml"):
        overlay = yaml.safe_load((DEFAULT_CONFIG.parent / name).read_text())
        cfg = validate_config(deep_merge(DEFAULTS, overlay), name)
        assert cfg["optimization"]["max_generations"] >= 1
        if name == "quick.yaml":
            # CI's profile: the impaired optimizations get the same tiny budget as the normal
            assert cfg["scenarios"]["max_generations"] == cfg["optimization"]["max_generations"]
    converge = yaml.safe_load((DEFAULT_CONFIG.parent / "converge.yaml").read_text())
    assert converge["results_dir"] != DEFAULTS["results_dir"]  # never overwrites the study


# --------------------------------------------------------------------------------------------
# defaults and overrides


def test_defaults_fill_missing_keys_and_missing_sections(tmp_path: Path) -> None:
    cfg = load_config(_write(tmp_path, "simulation:\n  step_hz: 1200\n"))
    assert cfg["simulation"] == {**DEFAULTS["simulation"], "step_hz": 1200}
    assert cfg["bench"] == DEFAULTS["bench"]  # whole section missing
    assert cfg["seed"] == DEFAULTS["seed"]
    assert load_config(_write(tmp_path, "", "empty.yaml")) == DEFAULTS


def test_validate_config_fills_defaults_without_mutating_its_input() -> None:
    given = {"seed": 3, "simulation": {}}
    cfg = validate_config(given, "snakemake config")
    assert cfg == {**DEFAULTS, "seed": 3}
    assert given == {"seed": 3, "simulation": {}}


def test_defaults_are_copies_not_shared_with_the_schema() -> None:
    first = validate_config({}, "a")
    first["simulation"]["step_hz"] = 1
    assert validate_config({}, "b")["simulation"]["step_hz"] == 2400


def test_overrides_deep_merge(tmp_path: Path) -> None:
    path = _write(tmp_path, "seed: 5\nsimulation:\n  step_hz: 1200\n  record_hz: 50\n")
    cfg = load_config(path, {"simulation": {"record_hz": 200}, "results_dir": "out"})
    assert cfg["simulation"]["step_hz"] == 1200  # kept from the file
    assert cfg["simulation"]["record_hz"] == 200  # replaced
    assert cfg["seed"] == 5 and cfg["results_dir"] == "out"


def test_deep_merge_does_not_mutate_inputs() -> None:
    base = {"a": {"b": 1, "c": 2}}
    over = {"a": {"c": 3}, "d": [1]}
    assert deep_merge(base, over) == {"a": {"b": 1, "c": 3}, "d": [1]}
    assert base == {"a": {"b": 1, "c": 2}} and over == {"a": {"c": 3}, "d": [1]}


def test_errors_from_overrides_say_so(tmp_path: Path) -> None:
    message = _error(_write(tmp_path, "seed: 5\n"), {"seed": 0})
    assert message.startswith(f"{tmp_path / 'cfg.yaml'} (overrides): seed:")


# --------------------------------------------------------------------------------------------
# errors


def test_unknown_nested_key(tmp_path: Path) -> None:
    path = _write(tmp_path, "simulation:\n  stp_hz: 1200\n")
    assert _error(path) == (
        f"{path}: simulation.stp_hz: unknown key; "
        "accepted keys: duration_s, fall_height_fraction, record_hz, step_hz"
    )


def test_unknown_top_level_key(tmp_path: Path) -> None:
    path = _write(tmp_path, "sead: 3\n")
    assert _error(path) == (
        f"{path}: sead: unknown key; accepted keys: "
        "bench, exo_loop, model, optimization, results_dir, scenarios, seed, sensitivity, "
        "simulation"
    )


def test_wrong_type(tmp_path: Path) -> None:
    path = _write(tmp_path, "simulation:\n  step_hz: fast\n")
    assert _error(path) == (
        f"{path}: simulation.step_hz: 'fast' is not of type 'integer'; accepted: integer >= 100"
    )


def test_float_is_not_an_integer(tmp_path: Path) -> None:
    message = _error(_write(tmp_path, "simulation:\n  step_hz: 2400.0\n"))
    assert "simulation.step_hz: 2400.0 is not of type 'integer'" in message


def test_yaml_exponent_without_dot_gets_a_hint(tmp_path: Path) -> None:
    message = _error(_write(tmp_path, "simulation:\n  duration_s: 1e1\n"))
    assert "simulation.duration_s: '1e1' is not of type 'number'" in message
    assert "write 1.0e3" in message and message.endswith("accepted: number > 0")


def test_section_of_wrong_type(tmp_path: Path) -> None:
    message = _error(_write(tmp_path, "bench: 3\n"))
    assert message.endswith(
        "bench: 3 is not of type 'object'; "
        "accepted: a mapping with keys duration_s, repeats, warmup"
    )


@pytest.mark.parametrize(
    ("text", "key", "accepted"),
    [
        ("simulation:\n  duration_s: 0\n", "simulation.duration_s", "number > 0"),
        ("simulation:\n  step_hz: 99\n", "simulation.step_hz", "integer >= 100"),
        ("simulation:\n  record_hz: 0\n", "simulation.record_hz", "integer >= 1"),
        (
            "simulation:\n  fall_height_fraction: 1.0\n",
            "simulation.fall_height_fraction",
            "number > 0 and < 1",
        ),
        ("bench:\n  repeats: 4\n", "bench.repeats", "integer >= 5"),
        ("bench:\n  warmup: 0\n", "bench.warmup", "integer >= 1"),
        ("model:\n  file: ''\n", "model.file", "non-empty string"),
    ],
)
def test_out_of_range(tmp_path: Path, text: str, key: str, accepted: str) -> None:
    path = _write(tmp_path, text)
    message = _error(path)
    assert message.startswith(f"{path}: {key}: ")
    assert message.endswith(f"; accepted: {accepted}")


def test_seed_zero_is_refused(tmp_path: Path) -> None:
    path = _write(tmp_path, "seed: 0\n")
    assert _error(path) == f"{path}: seed: 0 is less than the minimum of 1; accepted: integer >= 1"
    assert load_config(path, {"seed": 1})["seed"] == 1


def test_boolean_is_not_an_integer(tmp_path: Path) -> None:
    assert "seed: True is not of type 'integer'" in _error(_write(tmp_path, "seed: true\n"))


def test_several_errors_give_one_deterministic_line(tmp_path: Path) -> None:
    path = _write(tmp_path, "zzz: 1\nseed: 0\nsimulation:\n  step_hz: x\n  record_hz: 0\n")
    assert _error(path).startswith(f"{path}: seed: 0 is less than the minimum of 1")


@pytest.mark.parametrize(("text", "kind"), [("- 1\n- 2\n", "list"), ("just text\n", "str")])
def test_document_that_is_not_a_mapping(tmp_path: Path, text: str, kind: str) -> None:
    path = _write(tmp_path, text)
    assert _error(path) == (
        f"{path}: (top level): expected a mapping of sections, got {kind}; "
        "accepted keys: bench, exo_loop, model, optimization, results_dir, scenarios, seed, "
        "sensitivity, simulation"
    )


def test_validate_config_refuses_non_mapping() -> None:
    with pytest.raises(ConfigError, match=r"^snakemake: \(top level\): expected a mapping"):
        validate_config(["seed"], "snakemake")  # type: ignore[arg-type]


def test_invalid_yaml_names_file_and_line(tmp_path: Path) -> None:
    path = _write(tmp_path, "seed: 1\nsimulation: [1\nbench: 2\n")
    message = _error(path)
    assert message.startswith(f"{path}: line 3 column ") and "invalid YAML" in message


def test_missing_file_is_named(tmp_path: Path) -> None:
    path = tmp_path / "nowhere" / "config.yaml"
    message = _error(path)
    assert message.startswith(f"{path}: cannot read config file")
