"""How fast an optimization is still improving: SCONE's progress measure.

The stop criterion of ``kneeexo.optim.cmaes`` looks at the best objective found so far. That
number can stay flat while the population is still improving: when the start point, or one
lucky early sample, is better than anything the distribution has reached yet. SCONE (the tool
of Ong et al. 2019 and of the paper) measures progress on the per-generation best instead
(spot's ``optimizer::progress`` with ``fitness_history_bin_size`` 10 and SCONE's
``window_size`` 500; SCONE stops at ``min_progress``, 1e-5 by default, 1e-4 in its gait
examples). The definition used here:

1. take each generation's best objective over the last ``window`` generations;
2. bin them in groups of ``bin_size`` consecutive generations, keep each bin's minimum;
3. fit a straight line to the bin minima against generation number (least squares);
4. progress = -slope / (line at the window centre): the relative improvement per generation.

Positive means improving (0.001 = 0.1 % per generation), 0 or negative means no trend.
NaN for runs shorter than ``min_samples`` generations (SCONE's ``min_progress_samples``,
200). A warm-started impaired optimization spends its first generations on gaits that fall
(objective ~1000): a line through those says more about the falls than about the gait, so
``walking_progress``, which the study's scenario table and the optimization log report,
counts from the first generation whose best gait walked the full duration. A reader sees
whether a run stopped by its plateau or budget was still moving.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = ["progress", "walking_progress"]


def progress(generation_best: Sequence[float], window: int = 500, bin_size: int = 10,
             min_samples: int = 200) -> float:
    """SCONE's relative improvement per generation of the last ``window`` generations'
    best objectives (minimization); NaN for fewer than ``min_samples`` generations."""
    if window < 2 * bin_size or bin_size < 1:
        raise ValueError(f"progress: window ({window}) must hold at least two bins of "
                         f"bin_size ({bin_size}) generations")
    history = np.asarray(generation_best, float)
    if history.size < max(min_samples, 2 * bin_size):
        return float("nan")
    best = history[-window:]
    nbins = best.size // bin_size
    start = best.size - nbins * bin_size  # an incomplete oldest bin is left out
    minima = best[start:].reshape(nbins, bin_size).min(axis=1)
    centres = start + bin_size * np.arange(nbins) + 0.5 * (bin_size - 1)
    slope, intercept = np.polyfit(centres, minima, 1)
    at_centre = slope * 0.5 * (best.size - 1) + intercept
    return float(-slope / at_centre) if at_centre != 0 else float("nan")


def walking_progress(generation_best: Sequence[float], generation_walked: Sequence[float],
                     **kwargs: int) -> float:
    """``progress`` from the first generation whose best walked as long as any generation's
    best did (the full duration, in a run that found a walking gait)."""
    walked = np.asarray(generation_walked, float)
    if walked.size == 0:
        return float("nan")
    first = int(np.argmax(walked >= walked.max()))
    return progress(np.asarray(generation_best, float)[first:], **kwargs)
