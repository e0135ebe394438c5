"""Inter-run agreement: how far two runs of the impairment study give the same Table 2.

Two results folders of the pipeline (two base seeds, two machines, two commits) are compared
through the files the pipeline writes: ``sensitivity/table2.csv`` (the cells) and
``study/scenarios.csv`` (every start's objective and which start is the prediction), plus the
config recorded in ``scenarios/normal.h5`` (the grading settings). Issue 15's measure of
success is three figures, each with a target (``Targets``; docs/table2.md, "Comparing two
runs"):

1. **same sign**: the share of the table's cells whose sign is the same in both runs
   (target >= 90 %). A cell is one scenario x quantity x phase of the graded column the table
   reports (``delta``/``intensity``/``sign``, config ``sensitivity.phase_windows``). Every
   cell of the table counts in the denominator. It agrees in sign when both runs grade it with
   the same sign (``+``, ``-`` or ``0``), or when neither grades it for the same reason (both
   ``fell``, both ``phase not entered``): the table then shows the same mark in both. A cell
   graded in one run only (the scenario walked in one run and fell in the other) is a
   disagreement. The share over the cells graded in both is reported beside it.
2. **robust flips**: cells flagged robust (``robust`` true) in either run whose signs are
   opposite (``+`` against ``-``) in the two runs (target: none), counted as robust in A, in B
   and in both.
3. **objectives**: per impaired scenario, the relative difference of the two predictions'
   objectives ``|Ja - Jb| / min(Ja, Jb)``; within the tolerance when ``<= tolerance``
   (default 0.02). Target: at least 16 of the 18 impaired scenarios, given as a share
   (default 16/18) so that a smaller study (the quick profile's 6) has a target too: the
   required count is ``ceil(share x n)``. A scenario without a prediction in a run (no start
   walked) is never within.

And the stand-in CPU check: the number of cells whose row of ``table2.csv`` is identical,
character for character, in both runs (the CSV holds 6 significant digits; the same config and
seed on two machines should give the same file, so every row identical).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from kneeexo.analysis.sensitivity import COLUMNS, THRESHOLD_KEYS, grade, table_settings
from kneeexo.analysis.table2 import cell_text, read_table_csv
from kneeexo.io.atomic import write_text_atomic
from kneeexo.scenarios import NORMAL

__all__ = ["AgreementError", "Study", "Targets", "agreement_markdown", "check_comparable",
           "compare_cells", "compare_predictions", "compare_studies", "config_differences",
           "read_study", "relative_difference", "report_json", "write_agreement"]

TABLE = Path("sensitivity") / "table2.csv"
SCENARIOS = Path("study") / "scenarios.csv"
PROVENANCE = Path("scenarios") / f"{NORMAL}.h5"  # the normal gait's prediction: its config
KEY = ("scenario", "quantity", "phase")
SCENARIO_COLUMNS = ("scenario", "start", "is_prediction", "objective", "walked_full_duration",
                    "generations", "stop_reason")
CELL_COLUMNS = ("scenario", "quantity", "phase", "window", "unit", "shown_a", "shown_b",
                "delta_a", "delta_b", "intensity_a", "intensity_b", "sign_a", "sign_b",
                "robust_a", "robust_b", "agreement", "reason", "same_sign", "same_grade",
                "opposite", "robust_flip", "delta_equal", "identical")
# agreement of one cell, from the best to the worst
SAME_GRADE, SAME_SIGN, OTHER_SIGN, OPPOSITE = "same grade", "same sign", "sign differs", \
    "opposite"
ONLY_A, ONLY_B, NEITHER = "graded in A only", "graded in B only", "graded in neither"
_SETTING_KEYS = ("phase_windows", "robust_tolerance", "robust_share")


class AgreementError(ValueError):
    """Two results folders that cannot be compared; the message names the file and what
    differs."""


@dataclass(frozen=True)
class Targets:
    """Issue 15's targets: same-sign share, objective tolerance (relative), share of impaired
    scenarios within it. "No robust cell flips sign" is not a setting."""

    same_sign_share: float = 0.90
    objective_tolerance: float = 0.02
    scenario_share: float = 16 / 18

    def __post_init__(self) -> None:
        for name, high in (("same_sign_share", 1.0), ("objective_tolerance", math.inf),
                           ("scenario_share", 1.0)):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and 0.0 <= value <= high
                    and not math.isnan(value)):
                accepted = "a number >= 0" if high == math.inf else "a number in 0..1"
                option = "--" + name.replace("_", "-")
                raise AgreementError(f"{name} ({option}): {value!r}; accepted: {accepted}")

    def required(self, n: int) -> int:
        """Scenarios that must be within the tolerance out of ``n``."""
        return math.ceil(self.scenario_share * n - 1e-9)  # 16/18 x 18 is 16, not 17


@dataclass
class Study:
    """One results folder as the comparison reads it."""

    root: Path
    table: pd.DataFrame  # table2.csv as read_table_csv gives it, indexed by KEY
    raw: pd.DataFrame  # table2.csv as written (strings), indexed by KEY
    scenarios: pd.DataFrame  # study/scenarios.csv
    settings: dict[str, Any] | None  # config sensitivity of scenarios/normal.h5, or None
    provenance: dict[str, Any]  # commit, seed, platform, pinned numerics (where recorded)
    config: dict[str, Any] | None


def _require(path: Path, columns: tuple[str, ...]) -> None:
    if not path.is_file():
        raise AgreementError(f"{path}: not found; a results folder of the pipeline holds "
                             f"{TABLE} and {SCENARIOS} (run the pipeline, or give its "
                             "results directory)")
    try:
        header = pd.read_csv(path, nrows=0).columns
    except (pd.errors.EmptyDataError, pd.errors.ParserError) as exc:
        raise AgreementError(f"{path}: not a CSV table ({exc})") from None
    missing = [c for c in columns if c not in header]
    if missing:
        raise AgreementError(f"{path}: missing column(s) {', '.join(missing)}; accepted: the "
                             "columns the pipeline writes (docs/table2.md)")


def _settings(path: Path, config: Mapping[str, Any] | None) -> dict[str, Any] | None:
    if config is None or "sensitivity" not in config:
        return None
    settings = table_settings(config["sensitivity"], f"{path}: config")
    return {**{THRESHOLD_KEYS[q]: list(t) for q, t in settings.thresholds.items()},
            **{k: getattr(settings, k) for k in _SETTING_KEYS}}


def _provenance(path: Path) -> tuple[dict[str, Any], dict[str, Any] | None]:
    from kneeexo.io import read_attrs

    if not path.is_file():
        return {"file": None}, None
    attrs = read_attrs(path)
    numerics = attrs.get("numerics")
    if isinstance(numerics, str):
        import json

        numerics = json.loads(numerics)
    info = {"file": str(path), "git_revision": attrs.get("git_revision"),
            "git_dirty": attrs.get("git_dirty"), "seed": attrs.get("seed"),
            "platform": attrs.get("platform"), "created_utc": attrs.get("created_utc"),
            "numerics_pinned": (numerics or {}).get("pinned")}
    config = attrs.get("config")
    return info, config if isinstance(config, dict) else None


def read_study(results: str | Path) -> Study:
    """The files of one results folder (see the module docstring); errors name the file."""
    root = Path(results)
    if not root.is_dir():
        raise AgreementError(f"{root}: not a directory; accepted: a results folder of the "
                             "pipeline")
    table_path, scen_path = root / TABLE, root / SCENARIOS
    _require(table_path, COLUMNS)
    _require(scen_path, SCENARIO_COLUMNS)
    table = read_table_csv(table_path)
    # as written, for the character-for-character check (the pipeline's columns only, so a
    # newer version's extra column does not make every row differ)
    raw = pd.read_csv(table_path, dtype=str, keep_default_na=False)[list(COLUMNS)]
    duplicated = table.duplicated(list(KEY))
    if duplicated.any():
        first = table.loc[duplicated, list(KEY)].iloc[0]
        raise AgreementError(f"{table_path}: cell {' '.join(first)} appears twice")
    scenarios = pd.read_csv(scen_path, keep_default_na=False, na_values={"objective": [""]},
                            dtype={"stop_reason": str})
    for column in ("is_prediction", "walked_full_duration"):
        scenarios[column] = scenarios[column].astype(str).str.lower() == "true"
    impaired = set(scenarios["scenario"]) - {NORMAL}
    if set(table["scenario"]) != impaired:
        only_t = sorted(set(table["scenario"]) - impaired)
        only_s = sorted(impaired - set(table["scenario"]))
        raise AgreementError(f"{table_path} and {scen_path}: other scenarios (only in the "
                             f"table: {only_t or 'none'}; only in scenarios.csv: "
                             f"{only_s or 'none'}): the files come from different runs")
    info, config = _provenance(root / PROVENANCE)
    return Study(root, table.set_index(list(KEY), drop=False), raw.set_index(list(KEY)),
                 scenarios, _settings(root / PROVENANCE, config), info, config)


def _flatten(value: Any, prefix: str = "") -> dict[str, Any]:
    if isinstance(value, Mapping):
        out: dict[str, Any] = {}
        for k, v in value.items():
            out.update(_flatten(v, f"{prefix}{k}."))
        return out
    return {prefix[:-1]: value}


def config_differences(a: Study, b: Study) -> list[dict[str, Any]]:
    """The config keys whose values differ between the two runs (as recorded in
    scenarios/normal.h5): the seed for two seeds, paths for two clones."""
    if a.config is None or b.config is None:
        return []
    fa, fb = _flatten(a.config), _flatten(b.config)
    return [{"key": k, "a": fa.get(k), "b": fb.get(k)} for k in sorted(set(fa) | set(fb))
            if fa.get(k) != fb.get(k)]


def check_comparable(a: Study, b: Study) -> str:
    """Raise if the two studies' cells or grading settings differ; returns what was checked
    of the settings (for the report)."""
    ta, tb = a.root / TABLE, b.root / TABLE
    keys_a, keys_b = set(a.table.index), set(b.table.index)
    if keys_a != keys_b:
        only_a, only_b = sorted(keys_a - keys_b), sorted(keys_b - keys_a)
        example = " ".join((only_a or only_b)[0])
        raise AgreementError(f"{ta} and {tb} hold other cells: {len(only_a)} only in A, "
                             f"{len(only_b)} only in B (e.g. {example}); accepted: two runs "
                             "of the same scenario matrix")
    windows = a.table["window"] != b.table.loc[a.table.index, "window"]
    if windows.any():
        key = windows[windows].index[0]
        raise AgreementError(f"{ta} and {tb}: cell {' '.join(key)} graded over "
                             f"{a.table.loc[key, 'window']!r} against "
                             f"{b.table.loc[key, 'window']!r} phase windows (config "
                             "sensitivity.phase_windows): the grades do not compare")
    pa, pb = a.root / PROVENANCE, b.root / PROVENANCE
    if a.settings is not None and b.settings is not None:
        for key in a.settings:
            if a.settings[key] != b.settings[key]:
                raise AgreementError(
                    f"{pa} and {pb}: config sensitivity {key}: {a.settings[key]!r} against "
                    f"{b.settings[key]!r}; runs graded with other settings cannot be compared")
    for study in (a, b):
        if study.settings is not None:
            _check_grades(study)
    if a.settings is not None and b.settings is not None:
        return f"the same in both ({PROVENANCE}: config sensitivity)"
    missing = [str(p) for p, s in ((pa, a.settings), (pb, b.settings)) if s is None]
    return (f"not checked: no config sensitivity recorded in {', '.join(missing)} (the "
            "tables' phase windows agree)")



def _check_grades(study: Study) -> None:
    """Every graded cell's grade follows from its delta and the recorded thresholds: a table
    rebuilt with other thresholds (``kneeexo table --config``) is caught here. Deltas within
    1e-5 (relative) of a threshold are skipped: the CSV rounds to 6 digits."""
    assert study.settings is not None
    graded = study.table[study.table["intensity"].notna()]
    for key, row in graded.iterrows():
        thresholds = study.settings[THRESHOLD_KEYS[row["quantity"]]]
        delta = float(row["delta"])
        if any(abs(abs(delta) - t) <= 1e-5 * t for t in thresholds):
            continue
        intensity, sign = grade(delta, thresholds)
        if (intensity, sign) != (int(row["intensity"]), str(row["sign"])):
            raise AgreementError(
                f"{study.root / TABLE}: cell {' '.join(key)} is graded "
                f"{cell_text(row.to_dict())!r} but its delta {delta:g} gives {sign}{intensity} "
                f"with the thresholds {thresholds} of {study.root / PROVENANCE}: the table was "
                "built with other settings than the study's config")


def _graded(row: Mapping[str, Any]) -> bool:
    return not pd.isna(row["intensity"])


def _robust(row: Mapping[str, Any]) -> bool:
    return _graded(row) and not pd.isna(row["robust"]) and bool(row["robust"])


def _same_float(x: Any, y: Any) -> bool:
    if pd.isna(x) or pd.isna(y):
        return bool(pd.isna(x) and pd.isna(y))
    return float(x) == float(y)


def compare_cells(a: Study, b: Study) -> pd.DataFrame:
    """One row per cell (``CELL_COLUMNS``, in A's table order): both runs' grades and what
    agrees (see the module docstring). ``agreement``: same grade, same sign (other intensity),
    sign differs (0 against + or -), opposite (+ against -), graded in A only / in B only
    (``reason``: why the other did not grade it), graded in neither (``same_sign`` when for
    the same reason)."""
    rows = []
    for key in a.table.index:
        ra, rb = a.table.loc[key].to_dict(), b.table.loc[key].to_dict()
        ga, gb = _graded(ra), _graded(rb)
        same_sign = same_grade = opposite = False
        reason = ""
        if ga and gb:
            same_sign = ra["sign"] == rb["sign"]
            same_grade = same_sign and int(ra["intensity"]) == int(rb["intensity"])
            opposite = {ra["sign"], rb["sign"]} == {"+", "-"}
            agreement = (SAME_GRADE if same_grade else SAME_SIGN if same_sign
                         else OPPOSITE if opposite else OTHER_SIGN)
        elif ga or gb:
            agreement = ONLY_A if ga else ONLY_B
            reason = f"{'B' if ga else 'A'}: {(rb if ga else ra)['note']}"
        else:
            agreement = NEITHER
            same_sign = same_grade = ra["note"] == rb["note"]
            reason = (f"both: {ra['note']}" if same_sign
                      else f"A: {ra['note']}; B: {rb['note']}")
        robust_a, robust_b = _robust(ra), _robust(rb)
        rows.append({
            "scenario": key[0], "quantity": key[1], "phase": key[2], "window": ra["window"],
            "unit": ra["unit"], "shown_a": cell_text(ra), "shown_b": cell_text(rb),
            "delta_a": ra["delta"], "delta_b": rb["delta"],
            "intensity_a": ra["intensity"], "intensity_b": rb["intensity"],
            "sign_a": ra["sign"], "sign_b": rb["sign"], "robust_a": robust_a,
            "robust_b": robust_b, "agreement": agreement, "reason": reason,
            "same_sign": same_sign, "same_grade": same_grade, "opposite": opposite,
            "robust_flip": opposite and (robust_a or robust_b),
            "delta_equal": _same_float(ra["delta"], rb["delta"]),
            "identical": bool((a.raw.loc[key] == b.raw.loc[key]).all())})
    return pd.DataFrame(rows, columns=list(CELL_COLUMNS))


def _prediction(study: Study, name: str) -> dict[str, Any]:
    rows = study.scenarios[study.scenarios["scenario"] == name]
    chosen = rows[rows["is_prediction"]]
    if len(chosen) > 1:
        raise AgreementError(f"{study.root / SCENARIOS}: scenario {name} has "
                             f"{len(chosen)} predictions; accepted: at most one")
    out = {"starts": len(rows), "walking_starts": int(rows["walked_full_duration"].sum())}
    if chosen.empty:  # no start walked: no prediction
        return {**out, "prediction": None, "objective": None, "walked": False,
                "stop_reason": None}
    row = chosen.iloc[0]
    return {**out, "prediction": int(row["start"]), "objective": float(row["objective"]),
            "walked": bool(row["walked_full_duration"]), "stop_reason": row["stop_reason"]}


def relative_difference(ja: float, jb: float) -> float:
    """``|Ja - Jb| / min(Ja, Jb)`` (objectives are positive; inf if the smaller is not)."""
    low = min(ja, jb)
    if ja == jb:
        return 0.0
    return abs(ja - jb) / low if low > 0 else math.inf


def compare_predictions(a: Study, b: Study, tolerance: float) -> list[dict[str, Any]]:
    """Per scenario of the study (the normal gait first, marked ``impaired`` false): each
    run's prediction (start, objective, walked), the relative difference of the objectives and
    whether it is within ``tolerance``."""
    names_a = list(dict.fromkeys(a.scenarios["scenario"]))
    names_b = set(b.scenarios["scenario"])
    if set(names_a) != names_b:
        raise AgreementError(
            f"{a.root / SCENARIOS} and {b.root / SCENARIOS} hold other scenarios (only in "
            f"A: {sorted(set(names_a) - names_b) or 'none'}; only in B: "
            f"{sorted(names_b - set(names_a)) or 'none'})")
    names = sorted(names_a, key=lambda n: n != NORMAL)  # stable: A's order after normal
    out = []
    for name in names:
        pa, pb = _prediction(a, name), _prediction(b, name)
        row: dict[str, Any] = {"scenario": name, "impaired": name != NORMAL}
        row.update({f"{k}_a": v for k, v in pa.items()})
        row.update({f"{k}_b": v for k, v in pb.items()})
        both = pa["objective"] is not None and pb["objective"] is not None
        diff = relative_difference(pa["objective"], pb["objective"]) if both else None
        row["relative_difference"] = diff
        row["within"] = diff is not None and diff <= tolerance
        out.append(row)
    return out


def _share(n: int, of: int) -> float | None:
    return n / of if of else None


def compare_studies(results_a: str | Path, results_b: str | Path,
                    targets: Targets | None = None) -> tuple[dict[str, Any], pd.DataFrame]:
    """(report, cells) of two results folders: the report holds the totals, the per-scenario
    objectives and met / not met per target (a JSON-ready dict); ``cells`` is
    ``compare_cells``."""
    targets = targets or Targets()
    a, b = read_study(results_a), read_study(results_b)
    checked = check_comparable(a, b)
    cells = compare_cells(a, b)
    scenarios = compare_predictions(a, b, targets.objective_tolerance)
    n = len(cells)
    graded_both = cells["agreement"].isin([SAME_GRADE, SAME_SIGN, OTHER_SIGN, OPPOSITE])
    flips = cells[cells["robust_flip"]]
    robust_any = cells["robust_a"] | cells["robust_b"]
    totals = {
        "cells": n, "graded_in_both": int(graded_both.sum()),
        "same_sign": int(cells["same_sign"].sum()),
        "same_sign_share": _share(int(cells["same_sign"].sum()), n),
        "same_sign_share_of_graded": _share(int((cells["same_sign"] & graded_both).sum()),
                                            int(graded_both.sum())),
        "same_grade": int(cells["same_grade"].sum()),
        "same_grade_share": _share(int(cells["same_grade"].sum()), n),
        "sign_differs": int((cells["agreement"] == OTHER_SIGN).sum()),
        "opposite": int(cells["opposite"].sum()),
        "graded_in_a_only": int((cells["agreement"] == ONLY_A).sum()),
        "graded_in_b_only": int((cells["agreement"] == ONLY_B).sum()),
        "graded_in_neither": int((cells["agreement"] == NEITHER).sum()),
        "robust_in_a": int(cells["robust_a"].sum()), "robust_in_b": int(cells["robust_b"].sum()),
        "robust_flips": {"total": len(flips), "robust_in_a": int(flips["robust_a"].sum()),
                         "robust_in_b": int(flips["robust_b"].sum()),
                         "robust_in_both": int((flips["robust_a"] & flips["robust_b"]).sum())},
        "robust_sign_changes": int((robust_any & ~cells["same_sign"]).sum()),
        "delta_equal": int(cells["delta_equal"].sum()),
        "identical": int(cells["identical"].sum()),
    }
    impaired = [s for s in scenarios if s["impaired"]]
    within = sum(s["within"] for s in impaired)
    required = targets.required(len(impaired))
    share = totals["same_sign_share"]
    met = {"same_sign_share": share is not None and share >= targets.same_sign_share,
           "no_robust_flip": totals["robust_flips"]["total"] == 0,
           "objectives_within": len(impaired) > 0 and within >= required}
    report = {
        "a": {"results": str(a.root), **a.provenance},
        "b": {"results": str(b.root), **b.provenance},
        "settings": checked, "config_differences": config_differences(a, b),
        "targets": {**asdict(targets), "scenarios_required": required},
        "totals": totals,
        "scenarios": {"impaired": len(impaired), "within": within, "required": required,
                      "walked_in_a_only": [s["scenario"] for s in scenarios
                                           if s["walked_a"] and not s["walked_b"]],
                      "walked_in_b_only": [s["scenario"] for s in scenarios
                                           if s["walked_b"] and not s["walked_a"]],
                      "rows": scenarios},
        "met": met, "all_identical": n > 0 and totals["identical"] == n,
    }
    return report, cells


# --------------------------------------------------------------------------------------------
# the files


def _pct(share: float | None) -> str:
    return "n/a" if share is None else f"{100 * share:.1f} %"


def _met(ok: bool) -> str:
    return "met" if ok else "NOT met"


def _run_line(label: str, run: Mapping[str, Any]) -> str:
    if run.get("file") is None:
        return f"- {label}: `{run['results']}` (no {PROVENANCE}: commit and seed not recorded)"
    rev = str(run.get("git_revision") or "unknown")[:10]
    dirty = " (dirty)" if run.get("git_dirty") is True else ""
    return (f"- {label}: `{run['results']}`: commit {rev}{dirty}, seed {run.get('seed')}, "
            f"{run.get('platform')}, pinned numerics: {run.get('numerics_pinned')}")


def _number(value: Any, digits: str = ".4g") -> str:
    return "" if value is None or (isinstance(value, float) and math.isnan(value)) \
        else format(value, digits)


def _start(prediction: int | None) -> str:
    return "none walked" if prediction is None else f"start {prediction}"


def agreement_markdown(report: Mapping[str, Any], cells: pd.DataFrame,
                       max_differences: int = 10) -> str:
    """The human summary: the issue's three figures first, then the per-scenario objectives,
    then the cells that are not the same grade in both runs."""
    t, s, tg = report["totals"], report["scenarios"], report["targets"]
    flips, met = t["robust_flips"], report["met"]
    lines = ["# Agreement of two runs of the study", "",
             _run_line("A", report["a"]), _run_line("B", report["b"]),
             f"- grading settings: {report['settings']}"]
    diffs = report["config_differences"]
    if diffs:
        shown = ", ".join(f"{d['key']} ({d['a']!r} / {d['b']!r})"
                          for d in diffs[:max_differences])
        more = f" and {len(diffs) - max_differences} more" if len(diffs) > max_differences \
            else ""
        lines.append(f"- the configs differ in: {shown}{more}")
    lines += ["", "## Issue 15's measure", "",
              f"1. same sign: {t['same_sign']} of {t['cells']} cells "
              f"({_pct(t['same_sign_share'])}; target >= {_pct(tg['same_sign_share'])}: "
              f"{_met(met['same_sign_share'])}); of the {t['graded_in_both']} cells graded in "
              f"both runs: {_pct(t['same_sign_share_of_graded'])}",
              f"2. robust cells that flip sign (+ against -): {flips['total']} (robust in A "
              f"{flips['robust_in_a']}, in B {flips['robust_in_b']}, in both "
              f"{flips['robust_in_both']}; target: none: {_met(met['no_robust_flip'])})",
              f"3. predictions within {100 * tg['objective_tolerance']:g} % in objective: "
              f"{s['within']} of {s['impaired']} impaired scenarios (target >= "
              f"{s['required']}: {_met(met['objectives_within'])})", "",
              f"Also: same grade {t['same_grade']} of {t['cells']} "
              f"({_pct(t['same_grade_share'])}); opposite signs {t['opposite']}; 0 against "
              f"+/- {t['sign_differs']}; graded in A only {t['graded_in_a_only']}, in B only "
              f"{t['graded_in_b_only']}, in neither {t['graded_in_neither']}; robust cells "
              f"{t['robust_in_a']} in A, {t['robust_in_b']} in B, of which "
              f"{t['robust_sign_changes']} change sign in any way (to 0 or ungraded "
              f"included); identical rows of table2.csv {t['identical']} of {t['cells']}"
              + (" (the same table, cell for cell)" if report["all_identical"] else "") + "."]
    for label in ("a", "b"):
        other = "B" if label == "a" else "A"
        names = s[f"walked_in_{label}_only"]
        if names:
            lines.append(f"Walked in {label.upper()} only (fell in {other}: every cell of "
                         f"theirs disagrees): {', '.join(names)}.")
    lines += ["", "## Predictions per scenario", "",
              "| scenario | prediction A | objective A | prediction B | objective B | "
              "difference | within |", "|---|---|---|---|---|---|---|"]
    for r in s["rows"]:
        name = r["scenario"] + ("" if r["impaired"] else " (reference, not counted)")
        diff = r["relative_difference"]
        lines.append(f"| {name} | {_start(r['prediction_a'])} | "
                     f"{_number(r['objective_a'])} | "
                     f"{_start(r['prediction_b'])} | {_number(r['objective_b'])} "
                     f"| {'' if diff is None else _pct(diff)} | "
                     f"{'yes' if r['within'] else 'no'} |")
    differing = cells[~cells["same_grade"]]
    lines += ["", f"## Cells not the same grade in both runs ({len(differing)})", ""]
    if differing.empty:
        lines.append("None.")
    else:
        lines += ["| scenario | quantity | phase | A | B | agreement | delta A | delta B | "
                  "robust A / B |", "|---|---|---|---|---|---|---|---|---|"]
        for _, c in differing.iterrows():
            robust = f"{'yes' if c['robust_a'] else 'no'} / {'yes' if c['robust_b'] else 'no'}"
            what = c["agreement"] + (f" ({c['reason']})" if c["reason"] else "")
            lines.append(f"| {c['scenario']} | {c['quantity']} | {c['phase']} | {c['shown_a']} "
                         f"| {c['shown_b']} | {what} | {_number(c['delta_a'], '+.4g')} | "
                         f"{_number(c['delta_b'], '+.4g')} | {robust} |")
    return "\n".join(lines) + "\n"


def _jsonable(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None if math.isnan(value) else str(value)
    if hasattr(value, "item"):  # numpy scalars
        return _jsonable(value.item())
    return value


def report_json(report: Mapping[str, Any]) -> str:
    """The report as JSON text (inf as "inf", NaN as null)."""
    import json

    return json.dumps(_jsonable(report), indent=2) + "\n"


def write_agreement(report: Mapping[str, Any], cells: pd.DataFrame,
                    out_dir: str | Path) -> list[Path]:
    """``agreement.json``, ``agreement.md`` and ``cells.csv`` in ``out_dir``, atomically."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / "agreement.json", out / "agreement.md", out / "cells.csv"]
    write_text_atomic(paths[0], report_json(report))
    write_text_atomic(paths[1], agreement_markdown(report, cells, max_differences=50))
    write_text_atomic(paths[2], cells.to_csv(index=False, float_format="%.6g"))
    return paths
