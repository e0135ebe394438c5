"""Analysis of simulation results: gait events, strides, phases, validation and figures.

Reads result files through ``kneeexo.io`` only. ``kneeexo.analysis.figures`` (matplotlib) is
not imported here; import it explicitly where figures are made.
"""

from kneeexo.analysis.gait import (
    STATE_NAMES,
    gait_summary,
    heel_strikes,
    load_simulation,
    normalize_stride,
    phase_entries,
    phase_windows,
    strides,
)
from kneeexo.analysis.validation import compare_with_normative, speed_group_for

__all__ = [
    "STATE_NAMES",
    "compare_with_normative",
    "gait_summary",
    "heel_strikes",
    "load_simulation",
    "normalize_stride",
    "phase_entries",
    "phase_windows",
    "speed_group_for",
    "strides",
]
