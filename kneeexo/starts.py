"""Several independent starts per scenario, and the choice of the scenario's prediction.

A predictive simulation predicts the optimum of its objective; one CMA-ES run may stop in a
worse local optimum (docs/convergence.md: objectives of one scenario differed by up to 24 %
between two runs). So every scenario of the study is optimized ``scenarios.starts`` times,
each start its own Snakemake job (a cluster spreads them), and the best walking start is the
prediction.

What each start is
==================

Start ``k`` (1-based) of scenario ``name`` has the seed ``scenario_seed(seed, name, k)``.

- The normal gait: ``scenarios.normal_starts`` starts, every one from its shipped parameters
  (``config/params/normal_self.par``) at ``optimization.sigma0``: the starts differ in their
  seed only (the shipped gait is the one walking point there is; its step size is already
  wide). Its count is its own so that raising ``scenarios.starts`` in a finished study adds
  impaired starts and leaves the normal gait's prediction, every impaired start's origin, and
  so the finished starts, as they are.
- An impaired scenario:

  ======  =========================================================  =======================
  start   starting point (``origin``)                                initial step size
  ======  =========================================================  =======================
  1       its warm start: the prediction of its parent (the normal   ``scenarios.sigma0``
          gait, or with ``scenarios.chain`` the previous severity)
  2       the normal gait's prediction                               ``scenarios.sigma0``
  3, 5..  the warm start again                                       ``scenarios.wide_sigma0``
  4, 6..  the normal gait's prediction again                         ``scenarios.wide_sigma0``
  ======  =========================================================  =======================

  Without the chain (the default) the parent is the normal gait, so starts 1 and 2 share
  their starting point and differ in the seed; with it, start 2 is the other way into the
  scenario. The warm start is always a prediction, never a particular start, so the next
  severity's starts wait for all starts of the previous one.

The prediction
==============

``choose_prediction``: the start with the lowest objective among the starts that walked the
full duration (root attribute ``walked_full_duration``); a start that fell never wins, however
low its objective. Ties go to the lower start number. If no start walked, the scenario has no
prediction: it is reported as not walking, with what each start tried (``tried``), and the
published file is its start with the lowest objective (so downstream jobs see a fallen gait and
mark it). ``publish_prediction`` copies the chosen start's result and parameters to the
scenario's files (``results/scenarios/<name>.h5``, ``results/params/<name>.par``) and writes
the record ``results/predictions/<name>.json``; the starts' own files stay in
``results/starts/<name>/``.
"""

from __future__ import annotations

import json
import math
import shutil
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from kneeexo.scenarios import NORMAL, Scenario, scenario_seed

__all__ = ["SHIPPED", "Start", "choose_prediction", "publish_prediction", "read_prediction",
           "scenario_starts", "start_count", "start_record", "tried"]

SHIPPED = "shipped"  # origin of the normal gait's starts: its shipped parameters


@dataclass(frozen=True)
class Start:
    """One start of a scenario: its number, seed, starting point and initial step size.

    ``origin`` is the scenario whose prediction's parameters the start begins from, or
    ``SHIPPED`` for the normal gait's shipped parameters."""

    scenario: str
    number: int
    seed: int
    origin: str
    sigma0: float

    def describe(self) -> str:
        """E.g. ``start 3: from gas_contracture_mild's prediction, sigma0 0.2, seed 123``."""
        point = ("the shipped parameters" if self.origin == SHIPPED
                 else f"{self.origin}'s prediction")
        return f"start {self.number}: from {point}, sigma0 {self.sigma0:g}, seed {self.seed}"


def start_count(cfg: Mapping[str, Any], name: str) -> int:
    """How many starts scenario ``name`` has: ``scenarios.normal_starts`` for the normal gait,
    ``scenarios.starts`` for an impaired one."""
    return int(cfg["scenarios"]["normal_starts" if name == NORMAL else "starts"])


def scenario_starts(cfg: Mapping[str, Any], scenario: Scenario) -> list[Start]:
    """The starts of ``scenario`` under a validated config (see the module docstring)."""
    n = start_count(cfg, scenario.name)
    base = int(cfg["seed"])
    out = []
    for k in range(1, n + 1):
        seed = scenario_seed(base, scenario.name, k)
        if scenario.name == NORMAL:
            out.append(Start(scenario.name, k, seed, SHIPPED,
                             float(cfg["optimization"]["sigma0"])))
            continue
        origin = str(scenario.parent) if k % 2 == 1 else NORMAL
        key = "sigma0" if k <= 2 else "wide_sigma0"
        out.append(Start(scenario.name, k, seed, origin, float(cfg["scenarios"][key])))
    return out


def start_record(path: str | Path, number: int) -> dict[str, Any]:
    """What a start's result file says about it: start, seed, origin, sigma0, objective,
    walked (the full duration), walked_s, generations, stop_reason, restarts."""
    from kneeexo.io import read_attrs

    attrs = read_attrs(path)
    terms = json.loads(attrs.get("objective_terms") or "{}")
    objective = attrs.get("objective")
    return {"start": int(number), "seed": int(attrs["seed"]),
            "origin": attrs.get("start_origin"), "sigma0": attrs.get("sigma0"),
            "objective": float(objective) if _finite(objective) else None,
            "walked": bool(attrs.get("walked_full_duration")),
            "walked_s": terms.get("walked_s"), "generations": attrs.get("generations"),
            "stop_reason": attrs.get("stop_reason"),
            "restarts": len(json.loads(attrs.get("restarts") or "[]"))}


def _finite(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def choose_prediction(records: Sequence[Mapping[str, Any]]) -> int | None:
    """The start number of the prediction: the lowest finite objective among the records
    that walked the full duration (``walked`` true), ties to the lower start; None if none
    walked. Each record needs ``start``, ``objective`` and ``walked``."""
    walking = [r for r in records if r["walked"] and _finite(r["objective"])]
    if not walking:
        return None
    return int(min(walking, key=lambda r: (float(r["objective"]), int(r["start"])))["start"])


def _fallback(records: Sequence[Mapping[str, Any]]) -> int:
    """The start published for a scenario without a prediction: the lowest objective."""
    return int(min(records, key=lambda r: (float(r["objective"]) if _finite(r["objective"])
                                           else math.inf, int(r["start"])))["start"])


def tried(records: Sequence[Mapping[str, Any]]) -> str:
    """One line on what each start did, for a scenario that did not walk."""
    parts = []
    for r in records:
        walked = r.get("walked_s")
        parts.append(f"start {r['start']} (from {r.get('origin')}, sigma0 {r.get('sigma0')}, "
                     f"seed {r['seed']}): walked "
                     f"{'?' if walked is None else f'{float(walked):.2f}'} s, "
                     f"{r.get('generations')} generations, {r.get('stop_reason')}")
    return "; ".join(parts)


def publish_prediction(scenario: str, sims: Sequence[str | Path], pars: Sequence[str | Path],
                       sim_out: str | Path, par_out: str | Path,
                       record_out: str | Path) -> dict[str, Any]:
    """Pipeline step: choose the prediction among a scenario's starts (``sims[k-1]`` and
    ``pars[k-1]`` are start k's result file and parameters), copy it to the scenario's files
    and write the record (JSON: scenario, prediction (start number or null), published,
    walked, note, starts: one ``start_record`` each, with ``is_prediction``)."""
    from kneeexo.io.atomic import atomic_path, write_text_atomic

    if len(sims) != len(pars) or not sims:
        raise ValueError(f"{scenario}: {len(sims)} result files and {len(pars)} parameter "
                         "files; accepted: one of each per start, at least one start")
    records = [start_record(p, k) for k, p in enumerate(sims, start=1)]
    prediction = choose_prediction(records)
    published = prediction if prediction is not None else _fallback(records)
    for r in records:
        r["is_prediction"] = r["start"] == prediction
    note = ("" if prediction is not None else
            f"no start walked the full duration; tried: {tried(records)}")
    for src, dst in ((sims[published - 1], sim_out), (pars[published - 1], par_out)):
        Path(dst).parent.mkdir(parents=True, exist_ok=True)
        with atomic_path(dst) as tmp:
            shutil.copyfile(src, tmp)
    record = {"scenario": scenario, "prediction": prediction, "published": published,
              "walked": prediction is not None, "note": note, "starts": records}
    Path(record_out).parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(record_out, json.dumps(record, indent=1, allow_nan=False))
    return record


def read_prediction(path: str | Path) -> dict[str, Any]:
    """A record written by ``publish_prediction``."""
    with open(path, encoding="utf-8") as fh:
        return json.load(fh)

