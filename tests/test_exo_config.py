"""The exo config's schema (kneeexo/schemas/exo.schema.yaml) and what the loader makes of it.

The one-line error messages of bad values are in test_exo_tracking.py."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest
import yaml

from kneeexo.config import load_config, schema_path
from kneeexo.exo.config import SCHEMA, ExoConfigError, load_exo_config
from kneeexo.exo.output import exo_config_dict
from kneeexo.exo.types import JOINTS, TORQUE_REFERENCES

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "config" / "exo.yaml"


@pytest.fixture(scope="module")
def schema() -> dict:
    return yaml.safe_load(schema_path(SCHEMA).read_text(encoding="utf-8"))


def _walk(node: dict, where: str = "", in_item: bool = False):
    """(key path, subschema, inside a list item) of every property, also inside list items."""
    for name, sub in node.get("properties", {}).items():
        path = f"{where}.{name}" if where else name
        yield path, sub, in_item
        yield from _walk(sub, path, in_item)
        if isinstance(sub.get("items"), dict):
            yield from _walk(sub["items"], f"{path}[]", True)


def test_every_key_is_described_typed_and_defaulted_and_objects_are_closed(schema) -> None:
    assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    assert schema["additionalProperties"] is False
    keys = list(_walk(schema))
    assert len(keys) >= 30
    for where, sub, in_item in keys:
        assert sub.get("description"), f"{where} has no description"
        assert sub.get("type"), f"{where} has no type"
        # keys of list items are required instead of defaulted (see the schema's header)
        assert ("default" in sub) != in_item, where
        if sub["type"] == "object":
            assert sub.get("additionalProperties") is False, f"{where} is open"
        if isinstance(sub.get("items"), dict) and sub["items"].get("type") == "object":
            item = sub["items"]
            assert item.get("additionalProperties") is False, f"{where}[] is open"
            assert sorted(item["required"]) == sorted(item["properties"]), where


def test_the_enums_are_the_codes_values(schema) -> None:
    props = schema["properties"]
    assert props["disturbance"]["properties"]["joint"]["enum"] == list(JOINTS)
    assert props["tracking"]["properties"]["torque_reference"]["enum"] == \
        list(TORQUE_REFERENCES)


def test_the_shipped_file_is_the_schema_defaults(tmp_path) -> None:
    # config/exo.yaml writes every default out (with its source in a comment): an empty file
    # gives the same config, and so does one without the whole tracking section
    empty = tmp_path / "empty.yaml"
    empty.write_text("")
    defaults = load_config(empty, schema=SCHEMA)
    assert yaml.safe_load(CONFIG.read_text(encoding="utf-8")) == defaults
    shipped = load_exo_config(CONFIG)
    assert load_exo_config(empty) == dataclasses.replace(shipped, source=str(empty))
    partial = tmp_path / "partial.yaml"
    partial.write_text(yaml.safe_dump({k: v for k, v in defaults.items() if k != "tracking"}))
    assert load_exo_config(partial).tracking == shipped.tracking


def test_the_resolved_config_keeps_its_layout() -> None:
    # the tracking files record exo_config_dict as provenance: the sections of the file
    cfg = exo_config_dict(load_exo_config(CONFIG))
    raw = yaml.safe_load(CONFIG.read_text(encoding="utf-8"))
    assert list(cfg) == [*raw, "source"]
    assert cfg["impedance_sets"] == raw["impedance_sets"]
    assert cfg["stages"] == raw["stages"] and cfg["tracking"] == raw["tracking"]
    assert cfg["disturbance"] == raw["disturbance"]
    assert cfg["exo"]["thigh_com_m"] == raw["exo"]["thigh"]["com_m"]


def test_a_document_that_is_not_a_mapping(tmp_path) -> None:
    bad = tmp_path / "list.yaml"
    bad.write_text("- exo\n")
    with pytest.raises(ExoConfigError, match=r"list.yaml: \(top level\): expected a mapping .*"
                       "accepted keys: disturbance, exo, impedance_sets, stages, tracking"):
        load_exo_config(bad)
