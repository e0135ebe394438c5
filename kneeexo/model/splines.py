"""Natural cubic splines of one coordinate (OpenSim SimmSpline), compiled evaluation."""

from __future__ import annotations

from kneeexo.jit import njit


@njit
def _spline(m, k, x):
    """Scalar spline k at x: value, first and second derivative (linear beyond the ends)."""
    n = m.spl_nknot[k]
    knots = m.spl_knots[k]
    if x <= knots[0]:
        c = m.spl_coef[k, 0]
        return c[0] + c[1] * (x - knots[0]), c[1], 0.0
    if x >= knots[n - 1]:
        c = m.spl_coef[k, n - 2]
        t = knots[n - 1] - knots[n - 2]
        v = c[0] + t * (c[1] + t * (c[2] + t * c[3]))
        d = c[1] + t * (2.0 * c[2] + 3.0 * t * c[3])
        return v + d * (x - knots[n - 1]), d, 0.0
    seg = 0
    while seg < n - 2 and x >= knots[seg + 1]:
        seg += 1
    t = x - knots[seg]
    c = m.spl_coef[k, seg]
    v = c[0] + t * (c[1] + t * (c[2] + t * c[3]))
    d = c[1] + t * (2.0 * c[2] + 3.0 * t * c[3])
    dd = 2.0 * c[2] + 6.0 * t * c[3]
    return v, d, dd
