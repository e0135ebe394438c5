"""Path lengths and moment arms: against the derived OpenSim tables, and -dL/dq."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from kneeexo.model.muscles import muscle_geometry

TABLE = Path(__file__).parent / "data" / "gait9dof18musc_Thelen_20170320.momentarms.md"


def _reference():
    """{(hip, knee, ankle) deg: {muscle: (L, r_hip, r_knee, r_ankle)}} from the markdown."""
    out, pose = {}, None
    for line in TABLE.read_text().splitlines():
        mp = re.match(r"pose \(deg\) hip=(\S+) knee=(\S+) ankle=(\S+)", line)
        if mp:
            pose = tuple(float(x) for x in mp.groups())
            out[pose] = {}
            continue
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if pose is not None and len(cells) == 5 and re.match(r"^[+-]?[0-9.]+$", cells[1]):
            out[pose][cells[0]] = tuple(float(c) for c in cells[1:])
    return out


REF = _reference()


@pytest.mark.parametrize("pose", sorted(REF))
def test_lengths_and_moment_arms_match_opensim_tables(model, pose):
    q = np.zeros(model.nq)
    q[3:6] = np.radians(pose)
    q[6:9] = np.radians(pose)
    lmt, _, marm = muscle_geometry(model.arrays, q)
    assert len(REF[pose]) == 9
    for name, (L, r_hip, r_knee, r_ankle) in REF[pose].items():
        for side, cols in (("r", (3, 4, 5)), ("l", (6, 7, 8))):
            i = model.muscle_index(f"{name}_{side}")
            # the tables are rounded to 0.1 mm; 0.15 mm allows rounding plus the tables'
            # central-difference error, and is 20x below the smallest moment arm compared
            assert lmt[i] == pytest.approx(L, abs=1.5e-4), name
            for c, ref in zip(cols, (r_hip, r_knee, r_ankle), strict=True):
                assert marm[i, c] == pytest.approx(ref, abs=1.5e-4), (name, side, c)
                if abs(ref) > 1e-3:
                    assert np.sign(marm[i, c]) == np.sign(ref)


def test_moment_arms_are_minus_path_length_derivative(model):
    m = model.arrays
    rng = np.random.default_rng(7)
    eps = 1e-7
    for _ in range(20):
        q = rng.uniform(-0.3, 0.3, model.nq)
        q[[4, 7]] = rng.uniform(-1.3, 0.0, 2)  # knees flexed (negative), as when walking
        _, _, marm = muscle_geometry(m, q)
        for j in range(3, model.nq):
            dq = np.zeros(model.nq)
            dq[j] = eps
            lp = muscle_geometry(m, q + dq)[0]
            lm = muscle_geometry(m, q - dq)[0]
            fd = -(lp - lm) / (2 * eps)
            # conditional path points switch at their range ends; skip a derivative that
            # straddles a switch
            ok = np.abs(fd - marm[:, j]) < 1e-7
            assert ok.sum() >= model.nmus - 2, (j, fd - marm[:, j])


def test_lengthening_velocity_is_moment_arm_times_speed(model):
    rng = np.random.default_rng(8)
    q = rng.uniform(-0.4, 0.4, model.nq)
    qd = rng.uniform(-3, 3, model.nq)
    _, vmt, marm = muscle_geometry(model.arrays, q, qd)
    assert np.allclose(vmt, -marm @ qd, rtol=0, atol=1e-15)


def test_simm_spline_reproduces_a_cubic_exactly():
    # Forsythe-Malcolm-Moler end conditions take the third derivative of the cubic through the
    # four end knots, so a cubic is reproduced exactly (a natural spline would bend it at the
    # ends); three knots give zero end third derivatives, so a parabola is reproduced
    from kneeexo.model.spec import _simm_spline

    rng = np.random.default_rng(5)
    x = np.sort(rng.uniform(-2.0, 0.5, 7))
    for poly, knots in (([0.3, -1.2, 0.7, 0.25], x), ([0.3, -1.2, 0.7, 0.0], x[:3])):
        y = np.polyval(poly[::-1], knots)
        coef = _simm_spline(knots, y)
        for j in range(len(knots) - 1):
            t = np.linspace(0.0, knots[j + 1] - knots[j], 5)
            piece = coef[j, 0] + t * (coef[j, 1] + t * (coef[j, 2] + t * coef[j, 3]))
            np.testing.assert_allclose(piece, np.polyval(poly[::-1], knots[j] + t),
                                       rtol=0, atol=1e-12)
