"""Natural cubic splines of one coordinate (OpenSim SimmSpline), compiled evaluation."""

from __future__ import annotations

from kneeexo.jit import kernel, uidx


@kernel
def _spline(m, k, x):
    """Scalar spline k at x: value, first and second derivative (linear beyond the ends).

    Indexes the coefficient table directly (no array views: a view costs a reference-count
    update in the hot loop), with unsigned indices (see kneeexo.jit.uidx).
    """
    n = m.spl_nknot[k]
    knots = m.spl_knots
    coef = m.spl_coef
    last = uidx(n - 1)
    if x <= knots[k, 0]:
        return coef[k, 0, 0] + coef[k, 0, 1] * (x - knots[k, 0]), coef[k, 0, 1], 0.0
    if x >= knots[k, last]:
        j = uidx(n - 2)
        v, d = _cubic(coef, k, j, knots[k, last] - knots[k, j])
        return v + d * (x - knots[k, last]), d, 0.0
    j = _interval(knots, k, n, x)
    t = x - knots[k, j]
    v, d = _cubic(coef, k, j, t)
    dd = 2.0 * coef[k, j, 2] + 6.0 * t * coef[k, j, 3]
    return v, d, dd


@kernel(inline="always")
def _cubic(coef, k, j, t):
    """Piece j of spline k at t past its knot: value and slope."""
    v = coef[k, j, 0] + t * (coef[k, j, 1] + t * (coef[k, j, 2] + t * coef[k, j, 3]))
    d = coef[k, j, 1] + t * (2.0 * coef[k, j, 2] + 3.0 * t * coef[k, j, 3])
    return v, d


@kernel(inline="always")
def _interval(knots, k, n, x):
    """The knot interval of x inside spline k's n knots, as an unsigned index."""
    j = 0
    while j < n - 2 and x >= knots[k, uidx(j + 1)]:
        j += 1
    return uidx(j)


@kernel(inline="always")
def _spline_pair(m, kx, ky, x):
    """Splines kx and ky at x, which share kx's knots (a moving point's x and y): one interval
    search for both. Returns x value, x slope, y value, y slope (linear beyond the ends)."""
    n = m.spl_nknot[kx]
    knots = m.spl_knots
    coef = m.spl_coef
    if x <= knots[kx, 0]:
        t = x - knots[kx, 0]
        return (coef[kx, 0, 0] + coef[kx, 0, 1] * t, coef[kx, 0, 1],
                coef[ky, 0, 0] + coef[ky, 0, 1] * t, coef[ky, 0, 1])
    beyond = 0.0
    last = uidx(n - 1)
    if x >= knots[kx, last]:
        j = uidx(n - 2)
        beyond = x - knots[kx, last]
        t = knots[kx, last] - knots[kx, j]
    else:
        j = _interval(knots, kx, n, x)
        t = x - knots[kx, j]
    vx, dx = _cubic(coef, kx, j, t)
    vy, dy = _cubic(coef, ky, j, t)
    if beyond != 0.0:
        vx += dx * beyond
        vy += dy * beyond
    return vx, dx, vy, dy
