"""Parameter files: one free parameter a line, `name value std lower upper` (like SCONE .par).

Lines starting with `#` are comments. `value` is the current (best or initial) value, `std`
the initial search width of the optimizer, `lower`/`upper` the bounds. A set of parameters
is kept in file order, which is the order of the optimized vector. `read_parameters` refuses
(``ParameterError`` naming file, line and entry) a line without five fields, a non-number, a
non-finite value, std < 0, lower > upper, a value outside its bounds and a duplicate name;
``kneeexo.optim.run.make_task`` then refuses missing controller parameters and unknown names
(the initial-state offsets `<coordinate>.offset` are optional, 0 when absent).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from kneeexo.io.atomic import write_text_atomic


class ParameterError(ValueError):
    """A parameter file or vector that cannot be used; names the file and the entries."""


@dataclass
class ParameterSet:
    names: list[str]
    value: np.ndarray
    std: np.ndarray
    lower: np.ndarray
    upper: np.ndarray

    def __len__(self) -> int:
        return len(self.names)

    def as_dict(self, x: np.ndarray | None = None) -> dict[str, float]:
        x = self.value if x is None else x
        return dict(zip(self.names, (float(v) for v in x), strict=True))


def read_parameters(path: str | Path) -> ParameterSet:
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise ParameterError(f"{path}: parameter file not found") from None
    names, rows = [], []
    for k, line in enumerate(text.splitlines(), 1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        parts = line.split()
        if len(parts) != 5:
            raise ParameterError(f"{path}:{k}: expected `name value std lower upper`, got "
                                 f"{len(parts)} fields")
        try:
            vals = [float(p) for p in parts[1:]]
        except ValueError:
            raise ParameterError(f"{path}:{k}: {parts[0]}: values must be numbers") from None
        if parts[0] in names:
            raise ParameterError(f"{path}:{k}: {parts[0]}: duplicate parameter")
        if not all(math.isfinite(v) for v in vals) or vals[2] > vals[3] or vals[1] < 0:
            raise ParameterError(f"{path}:{k}: {parts[0]}: need finite values, std >= 0 and "
                                 "lower <= upper")
        if not vals[2] <= vals[0] <= vals[3]:
            raise ParameterError(f"{path}:{k}: {parts[0]}: value {vals[0]} outside "
                                 f"[{vals[2]}, {vals[3]}]")
        names.append(parts[0])
        rows.append(vals)
    a = np.array(rows, float).reshape(-1, 4)
    return ParameterSet(names, a[:, 0].copy(), a[:, 1].copy(), a[:, 2].copy(), a[:, 3].copy())


def write_parameters(path: str | Path, params: ParameterSet, header: str = "") -> None:
    lines = [f"# {h}" for h in header.splitlines()] if header else []
    width = max(len(n) for n in params.names)
    lines.append(f"# {'name':<{width - 2}} value std lower upper")
    for i, n in enumerate(params.names):
        lines.append(f"{n:<{width}} {float(params.value[i])!r:>24} {float(params.std[i])!r:>24} "
                     f"{float(params.lower[i])!r:>8} {float(params.upper[i])!r:>8}")
    write_text_atomic(path, "\n".join(lines) + "\n")
