"""OpenSim 4 as the oracle of the muscle paths and of the muscle model.

The oracle is the source model file itself,
kneeexo/data/opensim/gait9dof18musc_Thelen_20170320.osim (provenance in
kneeexo/data/opensim/PROVENANCE.md), evaluated by the installed opensim package.

Paths: kneeexo transcribes the file's path points, conditional and moving points and the knee's
translation splines, keeps the points' z (3-D distances, as OpenSim) and the file has no
wrapping objects, and its splines are OpenSim's SimmSpline (spec._simm_spline), so lengths and
moment arms agree to round-off, except for the patella points below OpenSim's knee range
(PATELLA_CLAMP below).

Muscle model: kneeexo's Hill model differs from OpenSim's Thelen2003Muscle by design (tendon
curve, force-velocity, damping, activation). These tests pin the differences at the values
tabulated in docs/muscle_model.md, and check near-equality where the two agree by design.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import pytest

from kneeexo.io.opensim_files import source_model_file
from kneeexo.model.muscles import (
    _activation_step,
    _fiber_residual,
    _tendon_force,
    active_force_length,
    force_velocity,
    muscle_geometry,
    passive_force_length,
)
from kneeexo.model.splines import _spline
from tests.conftest import opensim_quiet

osim = opensim_quiet()

OSIM_FILE = source_model_file("ong2019")
NAMES = ["hamstrings", "bifemsh", "glut_max", "iliopsoas", "rect_fem", "vasti", "gastroc",
         "soleus", "tib_ant"]
PATELLA = {"rect_fem", "vasti"}  # the muscles with a MovingPathPoint
N_POSES = 300

# Same representation, so only round-off separates kneeexo from OpenSim: path lengths are sums
# of 2-4 distances of ~0.1 m computed through 3-4 rotations, exact to ~1e-16 m; the moment arms
# are analytic on both sides (kneeexo: -dL/dq of the path; OpenSim's MomentArmSolver: the
# generalized force of a unit tension, also exact, not a finite difference). Measured: <= 8e-16
# m for both. 1e-12 m leaves 1000x that, and a transcription error of 1 um would still show.
PATH_TOL_M = 1e-12
# OpenSim's ConditionalPathPoint::isActive accepts its coordinate 1e-5 rad outside the range;
# kneeexo's switch is at the range ends exactly. Poses this close to a switch are left out.
COND_BAND_RAD = 2e-5

# OpenSim 4's MovingPathPoint clamps its coordinate to the coordinate's range (knee_angle
# -120..10 deg); kneeexo extrapolates the patella splines linearly below -120 deg, down to its
# knee limit at -140 deg.
PATELLA_CLAMP = pytest.mark.xfail(strict=True, raises=AssertionError, reason=(
    "OpenSim clamps the patella points' knee angle at -120 deg; kneeexo extrapolates"))


# --- paths -------------------------------------------------------------------------------------


class Paths(NamedTuple):
    q: np.ndarray       # (N, nq) poses
    keep: np.ndarray    # (N,) pose is clear of every conditional-point switch
    L: np.ndarray       # (N, nmus) OpenSim path lengths [m]
    r: np.ndarray       # (N, nmus, nq) OpenSim moment arms [m], own-leg coordinates only


@pytest.fixture(scope="module")
def opensim_model():
    # opensim_quiet() has turned OpenSim's log file off, so loading writes nothing beside it
    osm = osim.Model(str(OSIM_FILE))
    return osm, osm.initSystem()


def _poses(model):
    """N_POSES random poses, hip/knee/ankle of both legs uniform within kneeexo's joint limits
    (the ranges it simulates: hip -30..120, knee -140..0, ankle -40..20 deg)."""
    a = model.arrays
    rng = np.random.default_rng(2019)
    q = np.zeros((N_POSES, model.nq))
    # the pelvis pose moves every path rigidly: random, to show it changes nothing
    q[:, 0] = rng.uniform(-1.0, 1.0, N_POSES)
    q[:, 1] = rng.uniform(0.8, 1.0, N_POSES)
    q[:, 2] = rng.uniform(-0.3, 0.3, N_POSES)
    for k, dof in enumerate(a.lim_dof):
        q[:, dof] = rng.uniform(a.lim_lower[k], a.lim_upper[k], N_POSES)
    return q


def _clear_of_switches(model, q):
    a = model.arrays
    keep = np.ones(q.shape[0], bool)
    for p in np.flatnonzero(a.pt_cond_dof >= 0):
        x = q[:, a.pt_cond_dof[p]]
        for end in a.pt_cond_range[p]:
            keep &= np.abs(x - end) > COND_BAND_RAD
    return keep


@pytest.fixture(scope="module")
def opensim_paths(model, opensim_model):
    osm, s = opensim_model
    coords = osm.getCoordinateSet()
    names = [coords.get(k).getName() for k in range(coords.getSize())]
    # the file's only coordinate kneeexo lacks is the locked lumbar_extension (torso on the
    # pelvis, a weld in kneeexo); it stays at its default -5 deg. No muscle attaches to the
    # torso, so it cannot change a path.
    assert sorted(names) == sorted([*model.coordinate_names, "lumbar_extension"])
    lumbar = coords.get("lumbar_extension")
    assert lumbar.getLocked(s) and lumbar.getValue(s) == pytest.approx(math.radians(-5.0))
    muscles = osm.getMuscles()
    assert sorted(muscles.get(k).getName() for k in range(muscles.getSize())) == sorted(
        model.muscle_names)
    q = _poses(model)
    cs = [coords.get(n) for n in model.coordinate_names]
    mus = [muscles.get(n) for n in model.muscle_names]
    legs = model.arrays.leg_dofs
    L = np.zeros((N_POSES, model.nmus))
    r = np.zeros((N_POSES, model.nmus, model.nq))
    for k in range(N_POSES):
        for c, v in zip(cs, q[k], strict=True):
            c.setValue(s, float(v), False)
        osm.realizePosition(s)
        for i, mu in enumerate(mus):
            L[k, i] = mu.getLength(s)
            for j in legs[model.arrays.mus_leg[i]]:
                r[k, i, j] = mu.computeMomentArm(s, cs[j])
    keep = _clear_of_switches(model, q)
    assert keep.sum() >= N_POSES - 2  # the band is 1e-5 of the ranges: rarely hit
    return Paths(q, keep, L, r)


def _kneeexo_paths(arrays, q):
    L = np.zeros((q.shape[0], arrays.mus_fmax.shape[0]))
    r = np.zeros((*L.shape, q.shape[1]))
    for k in range(q.shape[0]):
        L[k], _, r[k] = muscle_geometry(arrays, q[k])
    return L, r


@pytest.fixture(scope="module")
def kneeexo_paths(model, opensim_paths):
    return _kneeexo_paths(model.arrays, opensim_paths.q)


def _path_errors(model, name, ref, mine, rows):
    """Max |kneeexo - OpenSim| of the length and of the moment arms of one muscle over rows."""
    i = model.muscle_index(name)
    leg = model.arrays.leg_dofs[model.arrays.mus_leg[i]]
    L, r = mine
    dL = np.abs(L[rows, i] - ref.L[rows, i]).max()
    dr = np.abs(r[rows][:, i, leg] - ref.r[rows][:, i, leg]).max()
    return dL, dr


@pytest.mark.parametrize("name", [f"{n}_{s}" for s in "rl" for n in NAMES])
def test_paths_equal_opensim(model, opensim_model, opensim_paths, kneeexo_paths, name):
    # OpenSim's moment arm has kneeexo's sign (r = -dL/dq, positive = positive generalized
    # force per unit tension): compared as they are. The patella muscles only where OpenSim's
    # moving points follow their splines (PATELLA_CLAMP).
    rows = opensim_paths.keep.copy()
    if name.rsplit("_", 1)[0] in PATELLA:
        within = _within_opensim_knee_range(model, opensim_model[0], opensim_paths.q, name)
        assert within.sum() > 0.8 * N_POSES
        rows &= within
    dL, dr = _path_errors(model, name, opensim_paths, kneeexo_paths, rows)
    assert dL <= PATH_TOL_M and dr <= PATH_TOL_M, (name, dL, dr)
    i = model.muscle_index(name)
    other = model.arrays.leg_dofs[1 - model.arrays.mus_leg[i]]
    assert not kneeexo_paths[1][:, i, other].any()  # the other leg's joints: not spanned


def _opensim_splines(model, osm):
    """{kneeexo spline index: the OpenSim SimmSpline it transcribes}."""
    a = model.arrays
    out = {}
    joints = osm.getJointSet()
    for seg, name in enumerate(model.segment_names):
        for axis in (0, 1):
            k = int(a.seg_jspl[seg, axis])
            if k < 0:
                continue
            joint = next(joints.get(n) for n in range(joints.getSize())
                         if joints.get(n).getChildFrame().findBaseFrame().getName() == name)
            tr = osim.CustomJoint.safeDownCast(joint).getSpatialTransform()
            ax = tr.getTransformAxis(3 + axis)  # translation1 (x), translation2 (y)
            assert ax.getAxis().get(axis) == 1.0
            out[k] = osim.SimmSpline.safeDownCast(ax.get_function())
    for i, name in enumerate(model.muscle_names):
        pts = osm.getMuscles().get(name).getGeometryPath().getPathPointSet()
        for n, p in enumerate(range(a.mus_pt_adr[i], a.mus_pt_adr[i + 1])):
            kx, ky = (int(k) for k in a.pt_spline[p])
            if kx >= 0:
                mp = osim.MovingPathPoint.safeDownCast(pts.get(n))
                out[kx] = osim.SimmSpline.safeDownCast(mp.get_x_location())
                out[ky] = osim.SimmSpline.safeDownCast(mp.get_y_location())
    assert sorted(out) == list(range(a.spl_knots.shape[0]))
    return out


def test_spline_knots_and_values_equal_opensim(model, opensim_model):
    """The transcription: the same knots and values (either spline passes through them)."""
    a = model.arrays
    for k, f in _opensim_splines(model, opensim_model[0]).items():
        n = int(a.spl_nknot[k])
        assert f.getSize() == n
        # the same decimal strings parse to the same doubles: exact
        assert [f.getX(j) for j in range(n)] == list(a.spl_knots[k, :n])
        mine = [_spline(a, k, a.spl_knots[k, j])[0] for j in range(n)]
        # the last knot is the end of a cubic piece, evaluated with round-off (~1e-18 m)
        assert np.abs(np.array(mine) - [f.getY(j) for j in range(n)]).max() < 1e-15


def _within_opensim_knee_range(model, osm, q, name):
    """Poses where OpenSim's patella points follow their splines (not clamped)."""
    i = model.muscle_index(name)
    knee = model.arrays.leg_dofs[model.arrays.mus_leg[i], 1]
    c = osm.getCoordinateSet().get(model.coordinate_names[knee])
    return (q[:, knee] >= c.getRangeMin()) & (q[:, knee] <= c.getRangeMax())


@PATELLA_CLAMP
def test_patella_paths_beyond_opensim_knee_range(model, opensim_model, opensim_paths,
                                                  kneeexo_paths):
    for name in ("rect_fem_r", "vasti_r", "rect_fem_l", "vasti_l"):
        rows = opensim_paths.keep & ~_within_opensim_knee_range(model, opensim_model[0],
                                                                opensim_paths.q, name)
        assert rows.sum() > 20
        dL, dr = _path_errors(model, name, opensim_paths, kneeexo_paths, rows)
        assert dL <= PATH_TOL_M and dr <= PATH_TOL_M, (name, dL, dr)


# --- muscle model ------------------------------------------------------------------------------

# The comparison grid (docs/muscle_model.md): normalized fiber length, normalized fiber velocity
# (v / (vmax lopt), negative = shortening), activation, tendon strain
GRID_LM = np.linspace(0.5, 1.6, 12)
GRID_V = np.linspace(-1.0, 1.0, 21)
GRID_A = np.array([0.05, 0.1, 0.25, 0.5, 0.75, 1.0])
GRID_EPS = np.linspace(0.0, 0.05, 26)

# docs/muscle_model.md, the tables: |kneeexo - OpenSim Thelen2003Muscle| at matching states in
# units of Fmax, (max, median) over the grid, rounded to 3 decimals. Pinned to half a unit of
# the last digit: a change of either model's curves that moves a tabulated number fails here.
DOC_TOL = 5e-4
DOC_TENDON = {0.049: (0.064, 0.019), 0.1: (0.064, 0.021)}  # by tendon strain at Fmax
DOC_FIBER = {  # fiber force along the tendon: with kneeexo's damping, and without it
    "hamstrings": (0.228, 0.046, 0.175, 0.015),
    "bifemsh": (0.217, 0.042, 0.166, 0.014),
    "glut_max": (0.236, 0.048, 0.181, 0.016),
    "iliopsoas": (0.233, 0.048, 0.179, 0.016),
    "rect_fem": (0.235, 0.048, 0.180, 0.016),
    "vasti": (0.235, 0.048, 0.180, 0.016),
    "gastroc": (0.225, 0.045, 0.173, 0.015),
    "soleus": (0.214, 0.041, 0.164, 0.013),
    "tib_ant": (0.235, 0.048, 0.180, 0.016),
}
DOC_FIBER_BY_ACTIVATION = {  # all 18 muscles: with damping, and without it
    0.05: (0.100, 0.042, 0.032, 0.006),
    0.1: (0.100, 0.038, 0.052, 0.010),
    0.25: (0.100, 0.039, 0.071, 0.014),
    0.5: (0.100, 0.056, 0.073, 0.027),
    0.75: (0.160, 0.066, 0.111, 0.034),
    1.0: (0.236, 0.084, 0.181, 0.000),
}


class OsimState(NamedTuple):
    ft: float     # tendon force / Fmax
    fal: float    # active force-length multiplier
    fpe: float    # passive force-length multiplier
    fv: float     # force-velocity multiplier
    v: float      # normalized fiber velocity
    cos: float    # cosine of the pennation angle
    fiber: float  # (active + passive fiber force along the tendon) / Fmax


class OneMuscle:
    """One of the file's Thelen2003Muscles, alone between the ground and a slider, so that its
    path length (the slider coordinate) can be set freely. Every property but the path is
    copied from the file's muscle."""

    def __init__(self, source):
        self.osm = osim.Model()
        body = osim.Body("block", 1.0, osim.Vec3(0), osim.Inertia(1))
        self.osm.addBody(body)
        joint = osim.SliderJoint("slider", self.osm.getGround(), body)
        self.osm.addJoint(joint)
        mus = osim.Thelen2003Muscle(source.getName(), 1.0, 0.1, 0.1, 0.0)
        for k in range(source.getNumProperties()):
            prop = source.getPropertyByIndex(k).getName()
            if prop not in ("path", "components"):
                mus.updPropertyByName(prop).assign(source.getPropertyByName(prop))
        mus.addNewPathPoint("origin", self.osm.getGround(), osim.Vec3(0))
        mus.addNewPathPoint("insertion", body, osim.Vec3(0))
        self.osm.addForce(mus)
        self.s = self.osm.initSystem()
        self.mus = osim.Thelen2003Muscle.safeDownCast(self.osm.getMuscles().get(0))
        self.coord = joint.getCoordinate()
        self.lopt = self.mus.getOptimalFiberLength()
        self.lts = self.mus.getTendonSlackLength()
        self.width = self.lopt * math.sin(self.mus.getPennationAngleAtOptimalFiberLength())
        self.fmax = self.mus.getMaxIsometricForce()

    def state(self, a, lm_norm, eps):
        """OpenSim's values with activation a, fiber length lm_norm lopt and tendon strain eps;
        Thelen2003Muscle computes the fiber velocity from its force balance."""
        lm = lm_norm * self.lopt
        s, mus = self.s, self.mus
        self.coord.setValue(s, math.sqrt(lm * lm - self.width**2) + self.lts * (1.0 + eps))
        mus.setActivation(s, a)
        mus.setFiberLength(s, lm)
        self.osm.realizeDynamics(s)
        return OsimState(
            mus.getTendonForce(s) / self.fmax, mus.getActiveForceLengthMultiplier(s),
            mus.getPassiveForceMultiplier(s), mus.getForceVelocityMultiplier(s),
            mus.getNormalizedFiberVelocity(s), mus.getCosPennationAngle(s),
            (mus.getActiveFiberForceAlongTendon(s) + mus.getPassiveFiberForceAlongTendon(s))
            / self.fmax)

    def force_velocity(self, a, v, lm_norm=1.0):
        """Thelen's force-velocity multiplier at activation a and normalized velocity v.

        Thelen2003Muscle only inverts its curve (velocity from force), so this finds the
        tendon strain whose equilibrium velocity is v, at fiber length lm_norm lopt (default
        lopt: f_L = 1, no passive force).
        Thelen scales the maximum shortening velocity by 0.25 + 0.75 a: faster shortening would
        need a pulling tendon to push, so the multiplier is 0 there (the tendon goes slack).
        """
        if self.state(a, lm_norm, 0.0).v >= v:
            return 0.0
        lo, hi = 0.0, 0.5
        assert self.state(a, lm_norm, hi).v > v
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            if self.state(a, lm_norm, mid).v < v:
                lo = mid
            else:
                hi = mid
        st = self.state(a, lm_norm, 0.5 * (lo + hi))
        assert abs(st.v - v) < 1e-9
        return st.fv


@pytest.fixture(scope="module")
def thelen(model, opensim_model):
    osm = opensim_model[0]
    return {n: OneMuscle(osim.Thelen2003Muscle.safeDownCast(osm.getMuscles().get(n)))
            for n in model.muscle_names}


@pytest.fixture(scope="module")
def thelen_fv(thelen):
    """(len(GRID_A), len(GRID_V)) Thelen force-velocity multipliers (vasti; the curve depends
    on Af, Flen and the extrapolation threshold only, which every muscle of the file leaves at
    OpenSim's defaults: checked below)."""
    one = thelen["vasti_r"]
    return np.array([[one.force_velocity(a, v) for v in GRID_V] for a in GRID_A])


def test_thelen_curve_constants_are_shared(thelen):
    props = {(m.mus.get_Af(), m.mus.get_Flen(), m.mus.get_fv_linear_extrap_threshold(),
              m.mus.get_KshapeActive()) for m in thelen.values()}
    assert props == {(0.25, 1.4, 0.95, 0.45)}  # OpenSim 4 defaults; kneeexo's Flen is 1.8


def test_thelen_force_velocity_is_the_same_for_every_fiber_length_and_muscle(thelen, thelen_fv):
    one = thelen["gastroc_r"]
    for a, v in ((0.5, -0.3), (0.1, 0.1), (1.0, 0.8)):
        # at 1.3 lopt the passive force is on and f_L = 0.82: Thelen's velocity depends on the
        # multiplier only
        ref = thelen_fv[list(GRID_A).index(a), int(np.argmin(np.abs(GRID_V - v)))]
        assert one.force_velocity(a, v, lm_norm=1.3) == pytest.approx(ref, abs=1e-9)


def test_force_length_and_pennation_equal_opensim(model, thelen):
    """Same curves by design (Thelen's Gaussian and exponential, the file's kPE and e0, a fiber
    of constant thickness): equal to round-off (values <= 1, exp and sqrt exact to ~1e-16;
    measured <= 3e-15)."""
    m = model.arrays
    for i, name in enumerate(model.muscle_names):
        one = thelen[name]
        for lm in GRID_LM:
            st = one.state(0.5, lm, 0.01)
            assert st.fal == pytest.approx(active_force_length(lm, m.fl_inv_width)[0], abs=1e-12)
            fpe = passive_force_length(lm, m.mus_pe_rate[i], m.mus_pe_inv_den[i])[0]
            assert st.fpe == pytest.approx(fpe, abs=1e-12)
            assert st.cos == pytest.approx(math.sqrt(1 - (m.mus_width[i] / (lm * m.mus_lopt[i]))
                                                     ** 2), abs=1e-12)
            # Thelen's fiber force is the same composition as kneeexo's (without damping):
            # the fiber-force comparison below composes OpenSim's multipliers this way
            assert st.fiber == pytest.approx((0.5 * st.fal * st.fv + st.fpe) * st.cos, abs=1e-12)


def test_concentric_force_velocity_at_full_activation_equals_opensim(model, thelen):
    """At a = 1 Thelen's shortening branch is kneeexo's Hill hyperbola (1 + v)/(1 - v/Af)."""
    m = model.arrays
    one = thelen["vasti_r"]
    seen = []
    for eps in np.linspace(0.0, 0.05, 101):
        st = one.state(1.0, 1.0, eps)
        if st.v > 0.0:
            break
        seen.append(st.v)
        mine = force_velocity(st.v, m.fv_inv_af, m.fv_flen, m.fv_b)[0]
        assert mine == pytest.approx(st.fv, abs=1e-12), st.v
    assert min(seen) == -1.0 and max(seen) > -0.01


def _stats(d):
    """(max, median) of |d|: the tables' "max" and "typical"."""
    return float(np.abs(d).max()), float(np.median(np.abs(d)))


def tendon_differences(model, thelen):
    """{tendon strain at Fmax: kneeexo - OpenSim tendon force / Fmax over GRID_EPS, all muscles
    with that strain}, kneeexo's from the engine's _tendon_force."""
    m = model.arrays
    out = {}
    for i, name in enumerate(model.muscle_names):
        one = thelen[name]
        lm = m.mus_lopt[i]
        cos_lm = math.sqrt(lm * lm - m.mus_width[i] ** 2)
        d = [_tendon_force(m, i, lm, cos_lm + m.mus_lts[i] * (1 + e)) / m.mus_fmax[i]
             - one.state(0.5, 1.0, e).ft for e in GRID_EPS]
        out.setdefault(round(float(m.mus_eps_t[i]), 3), []).append(d)
    return {k: np.array(v) for k, v in out.items()}


def fiber_differences(model, thelen, thelen_fv, damping=True):
    """{muscle: (GRID_A, GRID_LM, GRID_V) kneeexo - OpenSim fiber force along the tendon /
    Fmax}, kneeexo's from the engine's force balance (_fiber_residual)."""
    m = model.arrays if damping else model.arrays._replace(fiber_damping=0.0)
    out = {}
    for i, name in enumerate(model.muscle_names):
        one = thelen[name]
        lopt = m.mus_lopt[i]
        lmt = lopt + m.mus_lts[i]  # any: the fiber force does not depend on it
        d = np.zeros((GRID_A.size, GRID_LM.size, GRID_V.size))
        for il, ln in enumerate(GRID_LM):
            st = one.state(0.5, ln, 0.01)
            lm = ln * lopt
            for ia, a in enumerate(GRID_A):
                for iv, v in enumerate(GRID_V):
                    # h = 1 s: lm_prev sets the fiber velocity v vmax lopt
                    r, _, ft = _fiber_residual(m, i, lm, lm - v * m.mus_vmax[i] * lopt, 1.0,
                                               lmt, a)
                    mine = (ft - r) / m.mus_fmax[i]
                    theirs = (a * st.fal * thelen_fv[ia, iv] + st.fpe) * st.cos
                    d[ia, il, iv] = mine - theirs
        out[name] = d
    return out


def test_tendon_force_differences_are_as_documented(model, thelen):
    for eps_ref, d in tendon_differences(model, thelen).items():
        assert np.abs(d[:, 0]).max() < 1e-12  # slack at zero strain in both (to round-off)
        assert _stats(d) == pytest.approx(DOC_TENDON[eps_ref], abs=DOC_TOL), eps_ref


def test_fiber_force_differences_are_as_documented(model, thelen, thelen_fv):
    with_damping = fiber_differences(model, thelen, thelen_fv, damping=True)
    without = fiber_differences(model, thelen, thelen_fv, damping=False)
    for name, ref in DOC_FIBER.items():
        for side in "rl":
            got = (*_stats(with_damping[f"{name}_{side}"]), *_stats(without[f"{name}_{side}"]))
            assert got == pytest.approx(ref, abs=DOC_TOL), name
    every = np.stack(list(with_damping.values())), np.stack(list(without.values()))
    for ia, a in enumerate(GRID_A):
        got = (*_stats(every[0][:, ia]), *_stats(every[1][:, ia]))
        assert got == pytest.approx(DOC_FIBER_BY_ACTIVATION[a], abs=DOC_TOL), a


def test_activation_rate_differs_by_thelens_activation_dependent_time_constants(model, thelen):
    """kneeexo: da/dt = (u - a)/tau, tau = 10 / 40 ms. Thelen2003Muscle: tau_act (0.5 + 1.5 a)
    when u > a, tau_deact / (0.5 + 1.5 a) otherwise: the kneeexo rate is (0.5 + 1.5 a) times
    OpenSim's when activating and 1 / (0.5 + 1.5 a) times when deactivating (equal at a =
    1/3; factor 0.5..2 over a in 0..1)."""
    m = model.arrays
    one = thelen["vasti_r"]
    s, mus = one.s, one.mus
    one.coord.setValue(s, one.lopt + one.lts)
    h = 1e-9  # the exact step's rate (1 - exp(-h/tau))/h is 1/tau to h/(2 tau) = 5e-8
    e_act, e_deact = math.exp(-h / m.tau_act), math.exp(-h / m.tau_deact)
    levels = (0.05, 0.2, 0.5, 0.8, 1.0)
    for u in levels:
        for a in levels:
            if u == a:
                continue
            mus.setActivation(s, a)
            one.osm.realizeVelocity(s)
            controls = one.osm.updControls(s)
            controls.set(0, u)
            one.osm.setControls(s, controls)
            one.osm.realizeAcceleration(s)
            theirs = mus.getStateVariableDerivativeValue(s, "activation")
            mine = (_activation_step(u, a, e_act, e_deact) - a) / h
            factor = 0.5 + 1.5 * a
            assert mine / theirs == pytest.approx(factor if u > a else 1 / factor, rel=1e-6)
