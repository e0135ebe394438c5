"""SCONE's progress measure (kneeexo.optim.progress) on sequences with closed-form answers."""

import math

import numpy as np
import pytest

from kneeexo.optim.progress import progress, walking_progress


def test_straight_line_gives_its_relative_slope_at_the_window_centre():
    # best = 10 - 0.002 g over 500 generations: each bin's minimum is its last generation,
    # 4.5 after the bin centre, so the fitted line is 10 - 0.002 (g + 4.5) and progress is
    # 0.002 / (that line at the window centre, generation 249.5)
    g = np.arange(500)
    expected = 0.002 / (10.0 - 0.002 * (249.5 + 4.5))
    assert progress(10.0 - 0.002 * g) == pytest.approx(expected, rel=1e-9)


def test_flat_history_has_no_progress_and_worsening_is_negative():
    assert progress(np.full(300, 4.2)) == pytest.approx(0.0, abs=1e-15)
    assert progress(4.0 + 0.001 * np.arange(300)) < 0


def test_only_the_last_window_counts():
    # a steep early descent followed by 500 flat generations: no progress left
    history = np.concatenate([np.linspace(900.0, 5.0, 200), np.full(500, 5.0)])
    assert progress(history, window=500) == pytest.approx(0.0, abs=1e-15)
    assert progress(history, window=700) > 0


def test_runs_shorter_than_min_samples_have_no_progress_yet():
    history = 10.0 - 0.01 * np.arange(199)
    assert math.isnan(progress(history))
    assert progress(history, min_samples=100) > 0


def test_bins_keep_their_minimum_so_single_lucky_generations_do_not_dominate():
    # every tenth generation is a lucky 1.0; the others worsen: the bin minima are all 1.0
    history = np.linspace(5.0, 6.0, 400)
    history[::10] = 1.0
    assert progress(history) == pytest.approx(0.0, abs=1e-12)


def test_too_short_histories_are_nan_and_bad_windows_are_refused():
    assert math.isnan(progress([5.0] * 19, min_samples=0))
    with pytest.raises(ValueError, match="window"):
        progress([1.0] * 50, window=15, bin_size=10)


def test_walking_progress_leaves_out_the_generations_before_the_first_walking_gait():
    decline = 6.0 - 0.001 * np.arange(300)
    best = np.concatenate([np.linspace(900.0, 300.0, 80), decline])  # 80 falling generations
    walked = np.concatenate([np.linspace(1.0, 6.0, 80), np.full(300, 10.0)])
    assert walking_progress(best, walked) == pytest.approx(progress(decline), rel=1e-12)
    assert progress(best) > 10 * progress(decline)  # the falls would dominate the line
    assert math.isnan(walking_progress([], []))
