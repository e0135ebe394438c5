"""The impairment scenario matrix: config section ``scenarios`` -> named model changes.

The paper (the kneeexo paper, section III; GUIDE notes) studies normal gait plus every muscle
(HAMS, GAS, BFSH) x impairment x severity:

- contracture: optimal fiber length x 0.85 / 0.70 / 0.55 (mild / moderate / severe),
- weakness: max isometric force x 0.25 / 0.125 / 0.0625,

applied to the muscle of both legs: 1 + 3 x 2 x 3 = 19 scenarios, resolved here in a stable
order (normal first, then muscle, impairment, severity as configured) with names such as
``gas_contracture_moderate``. A scenario is data (``Scenario.changes``, in the form
``Model.with_muscle_changes`` takes); ``apply`` makes the impaired model.

Factors must lie in (0, 1]: impairments reduce a parameter (1 leaves it unchanged). Every
error is a ``ScenarioError`` with a one-line message naming the source, the key path and
what is accepted, like ``kneeexo.config``'s errors.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from kneeexo.model.spec import Model

__all__ = [
    "IMPAIRMENTS",
    "SEVERITIES",
    "Scenario",
    "ScenarioError",
    "apply",
    "base_muscle_names",
    "describe",
    "parent_of",
    "resolve_scenarios",
    "scenario_seed",
]

IMPAIRMENTS = ("contracture", "weakness")
SEVERITIES = ("mild", "moderate", "severe")
SIDES = ("both", "r", "l")
PARAMETERS = ("max_isometric_force", "optimal_fiber_length")  # Model.with_muscle_changes
ABBREVIATIONS = {"hamstrings": "hams", "gastroc": "gas", "bifemsh": "bfsh"}  # the paper's
NAME_PATTERN = re.compile(r"[a-z0-9_]+")
NORMAL = "normal"
_UNITS = {"optimal_fiber_length": "m", "max_isometric_force": "N"}
_SECTION_KEYS = ("chain", "contracture", "explore_after", "explore_sigma0", "max_generations",
                 "muscles", "normal_starts", "sides", "sigma0", "starts", "weakness",
                 "wide_sigma0")
# keys that were renamed: the old name is an error that names the new one
RENAMED_KEYS = {"seeds": "starts (several starts per scenario, each with its own seed and "
                         "starting point: kneeexo.starts)"}


class ScenarioError(ValueError):
    """An invalid scenario matrix; the message is one line naming source, key path and fix."""


@dataclass(frozen=True)
class Scenario:
    """One scenario of the study.

    ``changes`` maps full muscle names to {parameter: factor}, e.g.
    ``{"gastroc_r": {"optimal_fiber_length": 0.70}, "gastroc_l": {...}}``; empty for normal.
    ``parent`` is the scenario whose optimized parameters warm-start this one (None for
    normal, which starts from ``optimization.init``); read it with ``parent_of``.
    """

    name: str
    muscle: str | None
    impairment: str | None
    severity: str | None
    changes: dict[str, dict[str, float]] = field(default_factory=dict)
    parent: str | None = None


def base_muscle_names(muscle_names: list[str]) -> list[str]:
    """The model's muscle names without their _r/_l suffix, in model order, each once."""
    bases: list[str] = []
    for name in muscle_names:
        base = re.sub(r"_[rl]$", "", name)
        if base not in bases:
            bases.append(base)
    return bases


def _abbrev(muscle: str) -> str:
    return ABBREVIATIONS.get(muscle, muscle)


def _defaults() -> dict[str, Any]:
    from kneeexo.config import validate_config  # the schema is the one source of defaults

    return validate_config({}, "(built-in defaults)")["scenarios"]


def _section(cfg: Mapping[str, Any], source: str) -> dict[str, Any]:
    """cfg['scenarios'] with the schema defaults filled in (also for unvalidated dicts)."""
    from kneeexo.config import deep_merge

    given = cfg.get("scenarios", {})
    if not isinstance(given, Mapping):
        raise ScenarioError(f"{source}: scenarios: expected a mapping, got "
                            f"{type(given).__name__}; accepted keys: {', '.join(_SECTION_KEYS)}")
    for key in sorted(given):
        if key in RENAMED_KEYS:
            raise ScenarioError(f"{source}: scenarios.{key}: renamed; use scenarios."
                                f"{RENAMED_KEYS[key]}")
        if key not in _SECTION_KEYS:
            raise ScenarioError(f"{source}: scenarios.{key}: unknown key; accepted keys: "
                                f"{', '.join(_SECTION_KEYS)}")
    return deep_merge(_defaults(), given)


def _factor(value: Any, where: str, source: str) -> float:
    ok = isinstance(value, int | float) and not isinstance(value, bool)
    if not (ok and math.isfinite(value) and 0.0 < value <= 1.0):
        raise ScenarioError(f"{source}: {where}: {value!r} is not a factor in (0, 1]; "
                            "accepted: number > 0 and <= 1 (impairments reduce a parameter)")
    return float(value)


def _impairment(section: dict[str, Any], impairment: str, source: str) -> tuple[str, dict]:
    where = f"scenarios.{impairment}"
    spec = section[impairment]
    if not isinstance(spec, Mapping):
        raise ScenarioError(f"{source}: {where}: expected a mapping; accepted keys: "
                            "factors, parameter")
    for key in sorted(spec):
        if key not in ("factors", "parameter"):
            raise ScenarioError(f"{source}: {where}.{key}: unknown key; accepted keys: "
                                "factors, parameter")
    parameter = spec["parameter"]
    if parameter not in PARAMETERS:
        raise ScenarioError(f"{source}: {where}.parameter: unknown muscle parameter "
                            f"{parameter!r}; accepted: {', '.join(PARAMETERS)}")
    factors = spec["factors"]
    if not isinstance(factors, Mapping):
        raise ScenarioError(f"{source}: {where}.factors: expected a mapping; accepted keys: "
                            f"{', '.join(SEVERITIES)}")
    for key in sorted(factors, key=str):
        if key not in SEVERITIES:
            raise ScenarioError(f"{source}: {where}.factors.{key}: unknown severity; "
                                f"accepted: {', '.join(SEVERITIES)}")
    return parameter, {s: _factor(factors[s], f"{where}.factors.{s}", source)
                       for s in SEVERITIES}


def resolve_scenarios(cfg: Mapping[str, Any], muscle_names: list[str],
                      source: str = "config") -> list[Scenario]:
    """The scenarios of ``cfg['scenarios']`` for a model with ``muscle_names`` (full names,
    e.g. ``model.muscle_names``): normal first, then muscle x impairment x severity.

    Missing keys take the schema defaults, so a validated config and a bare dict both work.
    Raises ``ScenarioError`` (one line naming ``source`` and the key) on an unknown muscle,
    side, parameter or severity, a factor outside (0, 1], or a bad or duplicate name.
    """
    section = _section(cfg, source)
    bases = base_muscle_names(list(muscle_names))
    muscles = section["muscles"]
    if not isinstance(muscles, list) or not muscles:
        raise ScenarioError(f"{source}: scenarios.muscles: {muscles!r} is not a non-empty list; "
                            f"accepted: base muscle names of the model: {', '.join(bases)}")
    sides = section["sides"]
    if sides not in SIDES:
        raise ScenarioError(f"{source}: scenarios.sides: {sides!r} is not a side; "
                            f"accepted: {', '.join(SIDES)}")
    legs = ("r", "l") if sides == "both" else (sides,)
    for key in ("starts", "normal_starts"):
        starts = section[key]
        if not (isinstance(starts, int) and not isinstance(starts, bool) and starts >= 1):
            raise ScenarioError(f"{source}: scenarios.{key}: {starts!r} is not an integer >= 1; "
                                "accepted: integer >= 1")
    chain = section["chain"]
    if not isinstance(chain, bool):
        raise ScenarioError(f"{source}: scenarios.chain: {chain!r} is not a boolean; "
                            "accepted: true, false")
    impairments = {imp: _impairment(section, imp, source) for imp in IMPAIRMENTS}

    scenarios = [Scenario(NORMAL, None, None, None, {})]
    for k, muscle in enumerate(muscles):
        where = f"scenarios.muscles[{k}]"
        if muscle not in bases:
            raise ScenarioError(f"{source}: {where}: unknown muscle {muscle!r}; accepted: "
                                f"base muscle names of the model: {', '.join(bases)}")
        full = [f"{muscle}_{leg}" for leg in legs]
        missing = [n for n in full if n not in muscle_names]
        if missing:
            raise ScenarioError(f"{source}: {where}: the model has no muscle {missing[0]!r} "
                                f"(scenarios.sides: {sides}); accepted: base muscle names "
                                f"with both legs in the model")
        for imp in IMPAIRMENTS:
            parameter, factors = impairments[imp]
            for i, severity in enumerate(SEVERITIES):
                name = f"{_abbrev(muscle)}_{imp}_{severity}".lower()
                if not NAME_PATTERN.fullmatch(name):
                    raise ScenarioError(f"{source}: {where}: scenario name {name!r} is not "
                                        "valid; accepted: names matching [a-z0-9_]+")
                prev = f"{_abbrev(muscle)}_{imp}_{SEVERITIES[i - 1]}".lower()
                parent = prev if chain and i > 0 else NORMAL
                changes = {n: {parameter: factors[severity]} for n in full}
                scenarios.append(Scenario(name, muscle, imp, severity, changes, parent))
    seen: set[str] = set()
    for s in scenarios:
        if s.name in seen:
            raise ScenarioError(f"{source}: scenarios.muscles: scenario name {s.name!r} occurs "
                                "twice; accepted: each muscle once, with distinct abbreviations")
        seen.add(s.name)
    return scenarios


def scenario_seed(base_seed: int, name: str, start: int = 1) -> int:
    """The optimizer seed of start ``start`` (1..scenarios.starts) of scenario ``name``,
    derived from the config's ``seed``: the normal gait's first start uses ``base_seed``
    itself; every other (scenario, start) adds a stable hash (CRC-32) of both, so seeds
    differ between scenarios and starts and do not depend on the order or number of
    scenarios. (The hash input is the one of the former replicates, so start k has the seed
    replicate k had.)"""
    import zlib

    if start < 1:
        raise ValueError(f"start must be >= 1; got {start}")
    if name == NORMAL and start == 1:
        return int(base_seed)
    offset = zlib.crc32(f"{name}/{start}".encode())
    return 1 + (int(base_seed) + offset) % (2**31 - 2)  # cma wants 1 <= seed < 2**31


def parent_of(scenario: Scenario) -> str:
    """The scenario whose optimized parameters warm-start ``scenario``: normal, or with
    ``scenarios.chain`` the previous severity of the same muscle and impairment (mild ->
    normal, moderate -> mild, severe -> moderate). Raises ValueError for normal itself."""
    if scenario.parent is None:
        raise ValueError(f"{scenario.name}: has no parent scenario (it starts from "
                         "optimization.init)")
    return scenario.parent


def apply(model: Model, scenario: Scenario) -> Model:
    """The impaired model of ``scenario`` (a copy; ``model`` is not changed)."""
    return model.with_muscle_changes(scenario.changes)


def describe(scenario: Scenario, model: Model) -> str:
    """One line: the scenario name and each changed parameter, before -> after, e.g.
    ``gas_contracture_moderate: gastroc_r optimal_fiber_length 0.051 -> 0.0357 m; ...``."""
    if not scenario.changes:
        return f"{scenario.name}: no changes"
    after = apply(model, scenario)
    arrays = {"optimal_fiber_length": "mus_lopt", "max_isometric_force": "mus_fmax"}
    parts = []
    for muscle, params in scenario.changes.items():
        i = model.muscle_index(muscle)
        for parameter in params:
            old = float(getattr(model.arrays, arrays[parameter])[i])
            new = float(getattr(after.arrays, arrays[parameter])[i])
            parts.append(f"{muscle} {parameter} {old:.4g} -> {new:.4g} {_UNITS[parameter]}")
    return f"{scenario.name}: " + "; ".join(parts)
