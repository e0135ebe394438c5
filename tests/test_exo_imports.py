"""The exo package's import structure: no cycles, a leaf of value types, a config that loads
without numba."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import kneeexo.exo

PACKAGE = "kneeexo.exo"
FOLDER = Path(kneeexo.exo.__file__).parent
ROOT = Path(__file__).resolve().parents[1]


def _imports(path: Path) -> set[str]:
    """Every kneeexo.exo module that ``path`` imports, wherever the import statement stands
    (module level, under TYPE_CHECKING, inside a function): a cycle is a cycle in the design
    even where Python would not trip over it."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            # `from kneeexo.exo import x` may name a submodule x
            names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
        elif isinstance(node, ast.ImportFrom):  # relative import
            names = [f"{PACKAGE}.{node.module or ''}".rstrip(".")]
        else:
            continue
        out |= {n for n in names if n == PACKAGE or n.startswith(PACKAGE + ".")}
    return out


def _graph() -> dict[str, set[str]]:
    modules = {f"{PACKAGE}.{p.stem}": p for p in FOLDER.glob("*.py") if p.stem != "__init__"}
    modules[PACKAGE] = FOLDER / "__init__.py"
    return {name: {m for m in _imports(path) if m in modules and m != name}
            for name, path in modules.items()}


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import cycle as a path of module names, or None (depth-first search)."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                return path[path.index(nxt):] + [nxt]
            if nxt not in state and (found := visit(nxt)):
                return found
        path.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state and (found := visit(node)):
            return found
    return None


def test_the_cycle_finder_finds_a_cycle() -> None:
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": set()}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": set()}) is None


def test_exo_modules_import_each_other_without_a_cycle() -> None:
    graph = _graph()
    assert len(graph) >= 13  # every module of the package was parsed
    assert _cycle(graph) is None, " -> ".join(_cycle(graph) or [])
    # the package's __init__ is a facade: no module imports it, it imports none of them
    assert not [m for m, deps in graph.items() if PACKAGE in deps]
    assert graph[PACKAGE] == set()


def test_value_types_are_a_leaf() -> None:
    assert _graph()[f"{PACKAGE}.types"] == set()
    # the modules that reading the config and writing files need stay clear of numba
    for name in ("config", "metrics", "output", "figures"):
        assert f"{PACKAGE}.tracking" not in _graph()[f"{PACKAGE}.{name}"], name
        assert f"{PACKAGE}._kernel" not in _graph()[f"{PACKAGE}.{name}"], name


def test_validating_the_exo_config_does_not_import_numba() -> None:
    code = (
        "import sys\n"
        "from kneeexo.exo.config import load_exo_config\n"
        f"cfg = load_exo_config({str(ROOT / 'config' / 'exo.yaml')!r})\n"
        "assert len(cfg.impedance_sets) == 3\n"
        "print(sorted(m for m in sys.modules if m == 'numba' or m.startswith('numba.')))\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "[]"


def test_the_package_names_load_on_first_use() -> None:
    code = (
        "import sys, kneeexo.exo as exo\n"
        "assert 'numba' not in sys.modules\n"
        "assert exo.ExoParams().thigh_mass_kg == 8.0 and 'numba' not in sys.modules\n"
        "from kneeexo.exo import run_tracking, track_sets\n"
        "assert 'numba' in sys.modules\n"
        "assert sorted(exo.__all__) == exo.__all__ and all(hasattr(exo, n) for n in exo.__all__)\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, proc.stderr
