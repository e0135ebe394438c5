"""The project's own files (model, controller, shipped parameters, exo config), wherever the
command runs.

Config files name them by relative paths such as ``config/model/ong2019.yaml``. One rule
resolves such a path, for the Snakefile and the command alike; the first place that has the
file wins:

1. the path as given, if absolute or present in the working directory (a study folder that
   carries its own ``config/`` overrides the shipped files);
2. each of the ``bases`` (the Snakefile's folder; the folder of a ``--config`` file and its
   parent, so that ``--config ~/study/config/cfg.yaml`` finds ``~/study/config/...``);
3. the files shipped with the package: ``kneeexo/data/config`` is the checkout's ``config/``
   (a symlink there, real files in a wheel), so a pip-installed ``kneeexo`` finds its model
   from any folder.

A path found nowhere is returned as given, so that the reader's error names it.
"""

from __future__ import annotations

import copy
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

__all__ = ["PACKAGE_CONFIG", "SPEED_TAGS", "project_file", "resolve_config_paths",
           "shipped_params", "speed_tag", "speed_value"]

PACKAGE_CONFIG = Path(__file__).resolve().parent / "data" / "config"
SPEED_TAGS = ("self", "0p6", "1p0", "1p4")  # the normal gait's speed conditions (paper)

# The config keys that name project files (section, key).
_PATH_KEYS = (("model", "file"), ("optimization", "controller"), ("optimization", "init"))


def project_file(path: str | Path, bases: Iterable[str | Path] = ()) -> str:
    """The file a config path names (module docstring), as a string."""
    p = Path(path)
    if p.is_absolute() or p.exists():
        return str(p)
    for base in bases:
        if (Path(base) / p).exists():
            return str(Path(base) / p)
    parts = p.parts
    if parts and parts[0] == "config" and (PACKAGE_CONFIG.joinpath(*parts[1:])).exists():
        return str(PACKAGE_CONFIG.joinpath(*parts[1:]))
    return str(p)


def config_bases(config_file: str | Path | None) -> list[Path]:
    """Where the relative paths of a config file are looked for beyond the working directory:
    its folder and that folder's parent (a project's ``config/`` holds the config itself)."""
    if config_file is None:
        return []
    folder = Path(config_file).resolve().parent
    return [folder, folder.parent]


def resolve_config_paths(cfg: Mapping[str, Any],
                         bases: Iterable[str | Path] = ()) -> dict[str, Any]:
    """A copy of a validated config with its project-file paths resolved (``project_file``)."""
    out = copy.deepcopy(dict(cfg))
    bases = list(bases)
    for section, key in _PATH_KEYS:
        if section in out and key in out[section]:
            out[section][key] = project_file(out[section][key], bases)
    return out


def speed_tag(speed: str | float | None) -> str:
    """The file-name tag of a speed condition: 'self', or 0.6 (or '0.6', or the tag '0p6'
    itself) -> '0p6'."""
    if speed in ("self", None):
        return "self"
    if isinstance(speed, str) and "p" in speed:
        speed = speed_value(speed)
    return f"{float(speed):.1f}".replace(".", "p")


def speed_value(tag: str) -> str:
    """The speed condition of a tag: 'self', or '0p6' -> '0.6' (m/s)."""
    return tag if tag == "self" else tag.replace("p", ".")


def shipped_params(scenario: str, speed: str | float | None = "self",
                   bases: Iterable[str | Path] = ()) -> str:
    """The shipped optimized parameters of a scenario at a speed condition
    (``config/params/<scenario>_<tag>.par``), resolved like every project file."""
    return project_file(Path("config") / "params" / f"{scenario}_{speed_tag(speed)}.par",
                        bases)
