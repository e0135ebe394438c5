"""Natural cubic splines of one coordinate (OpenSim SimmSpline), compiled evaluation."""

from __future__ import annotations

from kneeexo.jit import kernel


@kernel
def _spline(m, k, x):
    """Scalar spline k at x: value, first and second derivative (linear beyond the ends).

    Indexes the coefficient table directly (no array views: a view costs a reference-count
    update in the hot loop).
    """
    n = m.spl_nknot[k]
    knots = m.spl_knots
    coef = m.spl_coef
    if x <= knots[k, 0]:
        return coef[k, 0, 0] + coef[k, 0, 1] * (x - knots[k, 0]), coef[k, 0, 1], 0.0
    if x >= knots[k, n - 1]:
        j = n - 2
        t = knots[k, n - 1] - knots[k, j]
        v = coef[k, j, 0] + t * (coef[k, j, 1] + t * (coef[k, j, 2] + t * coef[k, j, 3]))
        d = coef[k, j, 1] + t * (2.0 * coef[k, j, 2] + 3.0 * t * coef[k, j, 3])
        return v + d * (x - knots[k, n - 1]), d, 0.0
    j = 0
    while j < n - 2 and x >= knots[k, j + 1]:
        j += 1
    t = x - knots[k, j]
    v = coef[k, j, 0] + t * (coef[k, j, 1] + t * (coef[k, j, 2] + t * coef[k, j, 3]))
    d = coef[k, j, 1] + t * (2.0 * coef[k, j, 2] + 3.0 * t * coef[k, j, 3])
    dd = 2.0 * coef[k, j, 2] + 6.0 * t * coef[k, j, 3]
    return v, d, dd
