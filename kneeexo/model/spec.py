"""Model file (YAML) -> flat arrays for the compiled engine.

The model file transcribes OpenSim bodies; welded bodies (torso and head on the pelvis; calcn
and toes on the talus) are merged here into rigid *segments*, so the engine sees 7 segments and
9 generalized coordinates. Every array is prefixed by the entity it describes and its shape is
given in `ModelArrays`; sizes have names (`nq`, `nseg`, `nmus`, ...), as in MuJoCo.

Generalized coordinates q (nq = 9): pelvis_tx, pelvis_ty, pelvis_tilt, then hip_flexion,
knee_angle, ankle_angle of the right leg, then of the left leg (OpenSim names and signs).
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import yaml

from kneeexo.elementary import exp, sincos

ROOT_DOFS = 3  # pelvis tx, ty, tilt
MUSCLE_KEYS = {
    "name", "abbreviation", "max_isometric_force_N", "optimal_fiber_length_m",
    "tendon_slack_length_m", "pennation_angle_rad", "tendon_strain_at_max_force",
    "passive_strain_at_max_force", "passive_shape", "path",
}


class ModelError(ValueError):
    """A model file that cannot be used; the message names the file and the key."""


class ModelArrays(NamedTuple):
    """Constant model data passed to the compiled kernels (never written by them).

    Shapes: nq generalized coordinates, nseg rigid segments, nmus muscles, npt path points,
    nspl moving-point splines with nknot knots, nsph contact spheres, nlim joint limits.
    Lengths in m, angles in rad, forces in N; normalized muscle quantities by lopt and Fmax.
    """

    gravity: float                   # magnitude [m/s^2], acting along -y
    seg_parent: np.ndarray           # (nseg,) parent segment, -1 for the pelvis
    seg_dof: np.ndarray              # (nseg,) coordinate rotating the segment (pelvis: tilt)
    seg_joint: np.ndarray            # (nseg, 2) joint centre in the parent segment's frame
    seg_com: np.ndarray              # (nseg, 2) centre of mass in the segment's frame
    seg_mass: np.ndarray             # (nseg,) [kg]
    seg_inertia: np.ndarray          # (nseg,) Izz about the centre of mass [kg m^2]
    seg_jspl: np.ndarray             # (nseg, 2) splines of the joint centre x, y in the parent
    #                                  frame as functions of the segment's dof (-1: fixed)
    seg_anc: np.ndarray              # (nseg, 3) rotational leg dofs above the segment, -1 pad
    seg_common: np.ndarray           # (nseg, nseg) leading dofs of seg_anc two segments share
    dof_seg: np.ndarray              # (nq,) segment whose joint carries the dof (-1: tx, ty)
    dof_anc: np.ndarray              # (nq, nq) each dof's ancestors from its parent up, -1 pad
    #                                  (tree tx -> ty -> tilt -> legs; parents have lower indices)
    dof_nanc: np.ndarray             # (nq,) number of ancestors
    leg_dofs: np.ndarray             # (2, 3) hip, knee, ankle dof of right / left leg
    leg_foot_seg: np.ndarray         # (2,) foot segment of each leg
    leg_thigh_seg: np.ndarray        # (2,) thigh segment of each leg
    head_pos: np.ndarray             # (2,) head marker in the pelvis segment frame
    mus_leg: np.ndarray              # (nmus,) 0 right, 1 left
    mus_fmax: np.ndarray             # (nmus,) max isometric force [N]
    mus_lopt: np.ndarray             # (nmus,) optimal fiber length [m]
    mus_lts: np.ndarray              # (nmus,) tendon slack length [m]
    mus_width: np.ndarray            # (nmus,) lopt * sin(pennation at lopt) [m]
    mus_eps_t: np.ndarray            # (nmus,) tendon strain at Fmax
    mus_eps_m: np.ndarray            # (nmus,) passive fiber strain at Fmax
    mus_kpe: np.ndarray              # (nmus,) passive force-length shape factor
    mus_vmax: np.ndarray             # (nmus,) max contraction velocity [lopt/s]
    # derived from the above by derive_muscle_constants (reciprocals keep divisions out of
    # the fiber kernel): 1/lopt, 1/lts, 1/(vmax lopt), 1/eps_t, kPE/e0, 1/(exp(kPE) - 1),
    # and the admissible fiber length range [m]
    mus_inv_lopt: np.ndarray         # (nmus,)
    mus_inv_lts: np.ndarray          # (nmus,)
    mus_inv_vscale: np.ndarray       # (nmus,)
    mus_inv_eps_t: np.ndarray        # (nmus,)
    mus_pe_rate: np.ndarray          # (nmus,)
    mus_pe_inv_den: np.ndarray       # (nmus,)
    mus_lm_min: np.ndarray           # (nmus,) max(lopt sin(alpha_opt) / sin(alpha_max), 0.2 lopt)
    mus_lm_max: np.ndarray           # (nmus,) 2.5 lopt
    mus_pt_adr: np.ndarray           # (nmus + 1,) first path point of each muscle
    pt_seg: np.ndarray               # (npt,) segment of each path point
    pt_pos: np.ndarray               # (npt, 3) location in the segment frame (z for length)
    pt_cond_dof: np.ndarray          # (npt,) dof of a conditional point, -1 = always active
    pt_cond_range: np.ndarray        # (npt, 2) active range of that dof [rad]
    pt_spline: np.ndarray            # (npt, 2) moving-point splines of x, y; -1 = fixed point
    pt_len_prev: np.ndarray          # (npt,) constant length from the previous point of the
    #                                  path (both fixed in one segment, the previous one always
    #                                  active), -1 where it varies
    spl_dof: np.ndarray              # (nspl,) dof each scalar spline is a function of
    spl_knots: np.ndarray            # (nspl, nknot) knots [rad] (padded by repeating the last)
    spl_nknot: np.ndarray            # (nspl,) number of real knots
    spl_coef: np.ndarray             # (nspl, nknot - 1, 4) a0 + a1 t + a2 t^2 + a3 t^3,
    #                                  t = q - knot (OpenSim's SimmSpline)
    tau_act: float                   # activation time constant [s]
    tau_deact: float                 # deactivation time constant [s]
    act_min: float                   # minimum activation
    fl_width: float                  # Gaussian active force-length width (Thelen gamma)
    fv_af: float                     # force-velocity curvature (Thelen Af)
    fv_flen: float                   # max eccentric force multiplier
    fl_inv_width: float              # 1 / fl_width
    fv_inv_af: float                 # 1 / fv_af
    fv_b: float                      # (1 + 1/Af) / (Flen - 1): eccentric slope continuity
    fiber_damping: float             # Millard fiber damping (normalized)
    cos_penn_min: float              # cosine of the max pennation angle
    sph_seg: np.ndarray              # (nsph,) segment of each contact sphere
    sph_leg: np.ndarray              # (nsph,) leg of each contact sphere
    sph_pos: np.ndarray              # (nsph, 2) centre in the segment frame
    sph_radius: np.ndarray           # (nsph,) [m]
    cnt_stiffness: float             # Simbody effective stiffness s1 s2/(s1+s2), s = k^(2/3)
    cnt_dissipation: float           # effective dissipation [s/m] (stiffness-weighted)
    cnt_depth_share: float           # s_foot/(s_ground+s_foot): force point at this x depth
    cnt_mu_static: float             # effective friction coefficients (harmonic means)
    cnt_mu_dynamic: float
    cnt_mu_viscous: float            # [s/m]
    cnt_vt: float                    # friction transition velocity [m/s]
    lim_dof: np.ndarray              # (nlim,)
    lim_lower: np.ndarray            # (nlim,) [rad]
    lim_upper: np.ndarray            # (nlim,) [rad]
    lim_stiffness: np.ndarray        # (nlim,) [N m/rad]
    lim_damping: np.ndarray          # (nlim,) [N m s/rad]
    lim_transition: np.ndarray       # (nlim,) [rad]
    pelvis_ref: np.ndarray           # (2,) OpenSim pelvis body COM in segment 0's frame: the
                                     # point foot positions are measured from (SCONE)


@dataclass
class Model:
    """A resolved model: names, source dictionary and the kernel arrays."""

    name: str
    source: dict[str, Any]
    arrays: ModelArrays
    coordinate_names: list[str]
    segment_names: list[str]
    muscle_names: list[str]
    muscle_abbreviations: list[str]
    sphere_names: list[str]
    initial_positions: np.ndarray
    initial_speeds: np.ndarray
    path: str = ""

    @property
    def nq(self) -> int:
        return len(self.coordinate_names)

    @property
    def nmus(self) -> int:
        return len(self.muscle_names)

    @property
    def total_mass(self) -> float:
        return float(self.arrays.seg_mass.sum())

    def muscle_index(self, name: str) -> int:
        if name not in self.muscle_names:
            raise KeyError(f"unknown muscle {name!r}; accepted: {', '.join(self.muscle_names)}")
        return self.muscle_names.index(name)

    def with_fixed_joint_centres(self) -> Model:
        """A copy whose translating joints (the knee) are pins at `location_in_parent_m`.

        Used to compare the skeleton with engines that have no coupled joint translation.
        """
        new = copy.copy(self)
        new.arrays = self.arrays._replace(seg_jspl=-np.ones_like(self.arrays.seg_jspl))
        return new

    def with_muscle_changes(self, changes: dict[str, dict[str, float]]) -> Model:
        """A copy with muscle parameters scaled: {muscle_name: {parameter: factor}}.

        Accepted parameters: optimal_fiber_length, max_isometric_force. Pennation width is
        recomputed so the pennation at optimal length stays that of the model file.
        """
        a = self.arrays
        fmax, lopt, width = a.mus_fmax.copy(), a.mus_lopt.copy(), a.mus_width.copy()
        for name, params in changes.items():
            i = self.muscle_index(name)
            for key, factor in params.items():
                if not (isinstance(factor, int | float) and factor > 0 and math.isfinite(factor)):
                    raise ValueError(f"{name}.{key}: factor must be a positive number, "
                                     f"got {factor!r}")
                if key == "optimal_fiber_length":
                    lopt[i] *= factor
                    width[i] *= factor
                elif key == "max_isometric_force":
                    fmax[i] *= factor
                else:
                    raise KeyError(f"{name}.{key}: unknown muscle parameter; accepted: "
                                   "max_isometric_force, optimal_fiber_length")
        new = copy.copy(self)
        new.arrays = derive_muscle_constants(a._replace(mus_fmax=fmax, mus_lopt=lopt,
                                                        mus_width=width))
        return new


def _exp_array(x: np.ndarray) -> np.ndarray:
    """kneeexo.elementary.exp elementwise: model constants get the same bits on every CPU
    (numpy's exp and expm1 have CPU-specific vector variants). kPE is of order 1-10, so
    exp(kPE) - 1 loses nothing to cancellation."""
    return np.array([exp(float(v)) for v in np.asarray(x, float)])


def derive_muscle_constants(a: ModelArrays) -> ModelArrays:
    """The derived muscle arrays (reciprocals, fiber bounds) recomputed from the primary ones."""
    sin_max = math.sqrt(1.0 - a.cos_penn_min * a.cos_penn_min)
    return a._replace(
        mus_inv_lopt=1.0 / a.mus_lopt, mus_inv_lts=1.0 / a.mus_lts,
        mus_inv_vscale=1.0 / (a.mus_lopt * a.mus_vmax), mus_inv_eps_t=1.0 / a.mus_eps_t,
        mus_pe_rate=a.mus_kpe / a.mus_eps_m, mus_pe_inv_den=1.0 / (_exp_array(a.mus_kpe) - 1.0),
        mus_lm_min=np.maximum(a.mus_width / sin_max * 1.0000001, 0.2 * a.mus_lopt),
        mus_lm_max=2.5 * a.mus_lopt,
        fl_inv_width=1.0 / a.fl_width, fv_inv_af=1.0 / a.fv_af,
        fv_b=(1.0 + 1.0 / a.fv_af) / (a.fv_flen - 1.0),
    )


def vector_length(v: np.ndarray) -> float:
    """Euclidean length in plain IEEE arithmetic, summed in index order: np.linalg.norm goes
    through BLAS, whose kernels (picked by CPU) round differently, so a model built on another
    CPU would differ in the last bit (kneeexo.portable)."""
    total = 0.0
    for c in v:
        total += float(c) * float(c)
    return math.sqrt(total)


def fixed_path_lengths(a: ModelArrays) -> np.ndarray:
    """pt_len_prev: lengths of the path pieces that no coordinate can change.

    A piece between two fixed points of one segment keeps its length; the kernel adds it
    without the square root, and it contributes no moment arm.
    """
    out = -np.ones(a.pt_seg.shape[0])
    for i in range(a.mus_pt_adr.shape[0] - 1):
        for p in range(a.mus_pt_adr[i] + 1, a.mus_pt_adr[i + 1]):
            q = p - 1
            if (a.pt_seg[p] == a.pt_seg[q] and a.pt_spline[p, 0] < 0 and a.pt_spline[q, 0] < 0
                    and a.pt_cond_dof[q] < 0):
                out[p] = vector_length(a.pt_pos[p] - a.pt_pos[q])
    return out


# ---------------------------------------------------------------------------------------------
# loading


def _require(d: dict, key: str, where: str, file: str) -> Any:
    if key not in d:
        raise ModelError(f"{file}: {where}.{key}: missing")
    return d[key]


MATERIAL_KEYS = ("stiffness_Pa", "dissipation_s_per_m", "static_friction", "dynamic_friction",
                 "viscous_friction_s_per_m")


class ContactMaterial(NamedTuple):
    """One surface's HuntCrossleyForce::ContactParameters, as written in an OpenSim model."""

    stiffness: float          # [Pa]
    dissipation: float        # [s/m]
    mu_static: float
    mu_dynamic: float
    mu_viscous: float         # [s/m]


class ContactPair(NamedTuple):
    """What Simbody's HuntCrossleyForceImpl::calcForce computes from two materials."""

    stiffness: float          # s = s1 s2 / (s1 + s2) with s_i = k_i^(2/3)
    dissipation: float        # c = c1 s2/(s1+s2) + c2 s1/(s1+s2)
    depth_share: float        # s2/(s1+s2) of the ground's side: the force point's depth / d
    mu_static: float          # 2 mu1 mu2 / (mu1 + mu2), 0 when both are 0
    mu_dynamic: float
    mu_viscous: float

    def model_arrays(self) -> dict[str, float]:
        """The ModelArrays fields (cnt_*) that hold this pair."""
        return {f"cnt_{k}": v for k, v in self._asdict().items()}


def _material(cnt: dict, key: str, file: str) -> ContactMaterial:
    mat = _require(cnt, key, "contact", file)
    if not isinstance(mat, dict):
        raise ModelError(f"{file}: contact.{key}: expected a mapping of {', '.join(MATERIAL_KEYS)}")
    unknown = sorted(set(mat) - set(MATERIAL_KEYS))
    if unknown:
        raise ModelError(f"{file}: contact.{key}.{unknown[0]}: unknown key; accepted: "
                         f"{', '.join(MATERIAL_KEYS)}")
    vals = [float(_require(mat, k, f"contact.{key}", file)) for k in MATERIAL_KEYS]
    if vals[0] <= 0.0 or any(v < 0.0 or not math.isfinite(v) for v in vals):
        raise ModelError(f"{file}: contact.{key}: stiffness must be > 0 and every value finite "
                         f"and >= 0, got {dict(zip(MATERIAL_KEYS, vals, strict=True))}")
    return ContactMaterial(*vals)


def _harmonic(a: float, b: float) -> float:
    return 0.0 if a == 0.0 and b == 0.0 else 2.0 * a * b / (a + b)


def hunt_crossley_pair(ground: ContactMaterial, foot: ContactMaterial) -> ContactPair:
    """Effective contact parameters of ground (Simbody's surface 1) against a foot sphere."""
    s1 = math.cbrt(ground.stiffness * ground.stiffness)   # k^(2/3)
    s2 = math.cbrt(foot.stiffness * foot.stiffness)
    w1 = s2 / (s1 + s2)  # Simbody's s1: the ground's weight
    return ContactPair(
        stiffness=s1 * w1, dissipation=ground.dissipation * w1 + foot.dissipation * (1.0 - w1),
        depth_share=w1, mu_static=_harmonic(ground.mu_static, foot.mu_static),
        mu_dynamic=_harmonic(ground.mu_dynamic, foot.mu_dynamic),
        mu_viscous=_harmonic(ground.mu_viscous, foot.mu_viscous))


def _rot(angle: float) -> np.ndarray:
    s, c = sincos(angle)
    return np.array([[c, -s], [s, c]])


def _simm_spline(knots, values) -> np.ndarray:
    """(nknot - 1, 4) polynomial coefficients of OpenSim's SimmSpline through the knots.

    SimmSpline is Forsythe, Malcolm & Moler's cubic spline (Computer Methods for Mathematical
    Computations, 1977, `spline`): continuous second derivative, and at each end the third
    derivative of the cubic through the four nearest knots (two knots: a line; three: the
    end third derivatives zero). Not the natural spline: the two differ between the knots
    (0.2 mm in the knee's translation, tests/test_opensim_oracle.py).
    """
    x = np.asarray(knots, float)
    y = np.asarray(values, float)
    n = x.shape[0]
    if n < 2 or np.any(np.diff(x) <= 0):
        raise ValueError("a spline needs at least two increasing knots")
    if n == 2:
        slope = (y[1] - y[0]) / (x[1] - x[0])
        return np.array([[y[0], slope, 0.0, 0.0]])
    h = np.diff(x)
    slopes = np.diff(y) / h
    # tridiagonal system for sigma = y''/6 at the knots (FMM's c before scaling)
    diag = np.empty(n)
    rhs = np.zeros(n)
    diag[1:-1] = 2.0 * (h[:-1] + h[1:])
    rhs[1:-1] = slopes[1:] - slopes[:-1]
    diag[0], diag[-1] = -h[0], -h[-1]
    if n > 3:
        dd0 = rhs[2] / (x[3] - x[1]) - rhs[1] / (x[2] - x[0])
        dd1 = rhs[n - 2] / (x[n - 1] - x[n - 3]) - rhs[n - 3] / (x[n - 2] - x[n - 4])
        rhs[0] = dd0 * h[0] ** 2 / (x[3] - x[0])
        rhs[-1] = -dd1 * h[-1] ** 2 / (x[n - 1] - x[n - 4])
    for i in range(1, n):  # forward elimination; the off-diagonal of row i is h[i-1]
        t = h[i - 1] / diag[i - 1]
        diag[i] -= t * h[i - 1]
        rhs[i] -= t * rhs[i - 1]
    sigma = np.empty(n)
    sigma[-1] = rhs[-1] / diag[-1]
    for i in range(n - 2, -1, -1):
        sigma[i] = (rhs[i] - h[i] * sigma[i + 1]) / diag[i]
    b = slopes - h * (sigma[1:] + 2.0 * sigma[:-1])
    return np.stack([y[:-1], b, 3.0 * sigma[:-1], (sigma[1:] - sigma[:-1]) / h], axis=1)


def load_model(path: str | Path) -> Model:
    """Read a model file and resolve it to kernel arrays."""
    path = Path(path)
    try:
        src = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise ModelError(f"{path}: model file not found") from None
    except yaml.YAMLError as exc:
        raise ModelError(f"{path}: not valid YAML ({exc})") from None
    if not isinstance(src, dict):
        raise ModelError(f"{path}: the model file must be a mapping")
    return build_model(src, str(path))


def build_model(src: dict[str, Any], file: str = "<model>") -> Model:
    """Resolve a model dictionary (the parsed model file) to a `Model`."""
    sides = list(_require(src, "sides", "", file))
    if sides != ["r", "l"]:
        raise ModelError(f"{file}: sides: must be [r, l]; got {sides}")
    root_coords = list(_require(src, "root_coordinates", "", file))
    leg_coords = list(_require(src, "leg_coordinates", "", file))
    coord_names = root_coords + [f"{c}_{s}" for s in sides for c in leg_coords]
    nq = len(coord_names)
    if len(root_coords) != ROOT_DOFS or len(leg_coords) != 3:
        raise ModelError(f"{file}: expected 3 root and 3 leg coordinates")

    # OpenSim bodies, expanded per side: name -> dict with z sign
    bodies: list[dict] = []
    for b in _require(src, "bodies", "", file):
        bodies.append({**b, "zsign": 1.0})
    for s in sides:
        for b in _require(src, "leg_bodies", "", file):
            bb = copy.deepcopy(b)
            bb["name"] = f"{b['name']}_{s}"
            j = bb["joint"]
            if j["parent"] != "pelvis":
                j["parent"] = f"{j['parent']}_{s}"
            if "coordinate" in j:
                j["coordinate"] = f"{j['coordinate']}_{s}"
            bb["zsign"] = 1.0 if s == "r" else -1.0
            bodies.append(bb)
    by_name = {b["name"]: b for b in bodies}

    # segments: a planar/pin body starts one; welds attach to their parent's segment with a
    # fixed transform (body frame -> segment frame: p_seg = off + R p_body).
    seg_of: dict[str, tuple[int, np.ndarray, np.ndarray]] = {}
    body_z: dict[str, float] = {}  # z of each body frame origin (planar motion keeps it)
    seg_names: list[str] = []
    seg_parent, seg_dof, seg_joint, seg_jspl = [], [], [], []
    splines: list[tuple[int, np.ndarray, np.ndarray]] = []  # (dof, knots, coefficients)

    def parent_frame(j: dict, where: str) -> tuple[int, np.ndarray, np.ndarray]:
        """Segment, offset and rotation of a joint's parent body (bodies in parent order)."""
        pname = j["parent"]
        if pname not in seg_of:
            raise ModelError(f"{file}: {where}.parent: unknown or later body {pname!r}")
        return seg_of[pname]

    for b in bodies:
        j = b["joint"]
        jt = j.get("type")
        where = f"bodies[{b['name']}].joint"
        loc = j.get("location_in_parent_m", [0.0, 0.0])
        z_loc = float(loc[2]) if len(loc) > 2 else 0.0
        body_z[b["name"]] = body_z.get(j.get("parent"), 0.0) + b["zsign"] * z_loc
        if jt == "planar":
            seg_of[b["name"]] = (len(seg_names), np.zeros(2), np.eye(2))
            seg_names.append(b["name"])
            seg_parent.append(-1)
            seg_dof.append(2)
            seg_joint.append(np.zeros(2))
            seg_jspl.append((-1, -1))
        elif jt == "pin":
            pseg, poff, prot = parent_frame(j, where)
            loc = poff + prot @ np.asarray(j["location_in_parent_m"][:2], float)
            coord = j["coordinate"]
            if coord not in coord_names:
                raise ModelError(f"{file}: {where}.coordinate: unknown {coord!r}; accepted: "
                                 f"{', '.join(coord_names)}")
            if abs(math.atan2(prot[1, 0], prot[0, 0])) > 1e-12:
                raise ModelError(f"{file}: {where}: pin joints on rotated welds unsupported")
            seg_of[b["name"]] = (len(seg_names), np.zeros(2), np.eye(2))
            seg_names.append(b["name"])
            seg_parent.append(pseg)
            seg_dof.append(coord_names.index(coord))
            seg_joint.append(loc)
            jspl = [-1, -1]
            for axis, key in enumerate(("x", "y")):
                tr = j.get("translation", {}).get(key)
                if tr is not None:
                    splines.append((coord_names.index(coord),
                                    np.asarray(tr["knots_rad"], float),
                                    _simm_spline(tr["knots_rad"], tr["values_m"])))
                    jspl[axis] = len(splines) - 1
            if "translation" in j and (np.any(poff != 0) or -1 in jspl):
                raise ModelError(f"{file}: {where}.translation: needs x and y, parent at root")
            seg_jspl.append(tuple(jspl))
        elif jt == "weld":
            pseg, poff, prot = parent_frame(j, where)
            off = poff + prot @ np.asarray(j["location_in_parent_m"][:2], float)
            rot = prot @ _rot(float(j.get("angle_rad", 0.0)))
            seg_of[b["name"]] = (pseg, off, rot)
        else:
            raise ModelError(f"{file}: {where}.type: {jt!r}; accepted: planar, pin, weld")
    nseg = len(seg_names)

    # composite mass properties (parallel-axis theorem in each segment frame)
    mass = np.zeros(nseg)
    msum = np.zeros((nseg, 2))
    for b in bodies:
        s, off, rot = seg_of[b["name"]]
        m = float(b["mass_kg"])
        mass[s] += m
        msum[s] += m * (off + rot @ np.asarray(b["com_m"], float))
    com = msum / mass[:, None]
    inertia = np.zeros(nseg)
    for b in bodies:
        s, off, rot = seg_of[b["name"]]
        c = off + rot @ np.asarray(b["com_m"], float)
        inertia[s] += float(b["inertia_zz_kg_m2"]) + float(b["mass_kg"]) * float(
            np.sum((c - com[s]) ** 2))

    seg_parent_a = np.array(seg_parent, np.int64)
    seg_dof_a = np.array(seg_dof, np.int64)
    seg_anc = -np.ones((nseg, 3), np.int64)
    dof_seg = -np.ones(nq, np.int64)
    for s in range(nseg):
        dof_seg[seg_dof_a[s]] = s
        chain, k = [], s
        while k >= 0 and seg_parent_a[k] >= 0:
            chain.append(seg_dof_a[k])
            k = seg_parent_a[k]
        chain = chain[::-1]
        seg_anc[s, : len(chain)] = chain
    seg_common = np.zeros((nseg, nseg), np.int64)
    for s in range(nseg):
        for r in range(nseg):
            k = 0
            while k < 3 and seg_anc[s, k] >= 0 and seg_anc[s, k] == seg_anc[r, k]:
                k += 1
            seg_common[s, r] = k
    # the pelvis dofs form a chain (tx, ty, tilt); a leg dof's parent is its parent segment's
    dof_parent = np.arange(nq, dtype=np.int64) - 1
    for s in range(1, nseg):
        dof_parent[seg_dof_a[s]] = seg_dof_a[seg_parent_a[s]]
    if np.any(dof_parent >= np.arange(nq)):  # the tree factorization needs this order
        raise ModelError(f"{file}: coordinates must be listed parents before children")
    dof_anc = -np.ones((nq, nq), np.int64)
    dof_nanc = np.zeros(nq, np.int64)
    for i in range(nq):
        j = dof_parent[i]
        while j >= 0:
            dof_anc[i, dof_nanc[i]] = j
            dof_nanc[i] += 1
            j = dof_parent[j]

    def point_in_seg(body: str, loc, where: str) -> tuple[int, np.ndarray, float, np.ndarray]:
        if body not in seg_of:
            raise ModelError(f"{file}: {where}.body: unknown body {body!r}; accepted: "
                             f"{', '.join(sorted(by_name))}")
        s, off, rot = seg_of[body]
        loc = np.asarray(loc, float)
        z = float(loc[2]) if loc.size > 2 else 0.0
        return s, off + rot @ loc[:2], z, rot

    leg_dofs = np.array([[coord_names.index(f"{c}_{s}") for c in leg_coords] for s in sides])
    leg_foot_seg = np.array([seg_of[f"talus_{s}"][0] for s in sides])
    leg_thigh_seg = np.array([seg_of[f"femur_{s}"][0] for s in sides])
    head_pos = point_in_seg("head", [0.0, 0.0, 0.0], "head")[1]

    # muscles
    mm = _require(src, "muscle_model", "", file)
    mus_rows: list[dict] = []
    pts: list[tuple] = []
    mus_names, mus_abbr, mus_adr = [], [], [0]
    for li, s in enumerate(sides):
        zsign = 1.0 if s == "r" else -1.0
        for mu in _require(src, "muscles", "", file):
            unknown = set(mu) - MUSCLE_KEYS
            if unknown:
                raise ModelError(f"{file}: muscles[{mu.get('name')}]: unknown keys "
                                 f"{sorted(unknown)}; accepted: {sorted(MUSCLE_KEYS)}")
            name = f"{mu['name']}_{s}"
            for key in ("max_isometric_force_N", "optimal_fiber_length_m",
                        "tendon_slack_length_m", "tendon_strain_at_max_force"):
                v = _require(mu, key, f"muscles[{mu['name']}]", file)
                if not (isinstance(v, int | float) and v > 0):
                    raise ModelError(f"{file}: muscles[{mu['name']}].{key}: must be > 0, "
                                     f"got {v!r}")
            mus_names.append(name)
            mus_abbr.append(mu.get("abbreviation", mu["name"]))
            lopt = float(mu["optimal_fiber_length_m"])
            mus_rows.append(dict(
                leg=li, fmax=float(mu["max_isometric_force_N"]), lopt=lopt,
                lts=float(mu["tendon_slack_length_m"]),
                width=lopt * sincos(float(mu.get("pennation_angle_rad", 0.0)))[0],
                eps_t=float(mu["tendon_strain_at_max_force"]),
                eps_m=float(mu.get("passive_strain_at_max_force", mm["default_passive_strain"])),
                kpe=float(mu.get("passive_shape", mm["default_passive_shape"])),
                vmax=float(mm["max_contraction_velocity_lopt_per_s"]),
            ))
            for pi, p in enumerate(_require(mu, "path", f"muscles[{mu['name']}]", file)):
                where = f"muscles[{mu['name']}].path[{pi}]"
                body = p["body"] if p["body"] == "pelvis" else f"{p['body']}_{s}"
                sseg, xy, z, rot = point_in_seg(body, p["location_m"], where)
                z = body_z[body] + zsign * z  # ground-frame z of the point
                cond_dof, lo, hi = -1, 0.0, 0.0
                if "active_range" in p:
                    ar = p["active_range"]
                    cond_dof = coord_names.index(f"{ar['coordinate']}_{s}")
                    lo, hi = (float(v) for v in ar["range_rad"])
                spl = [-1, -1]
                if "moving" in p:
                    mv = p["moving"]
                    _, off, _ = seg_of[body]
                    if np.any(np.abs(rot - np.eye(2)) > 1e-12) or np.any(off != 0):
                        raise ModelError(f"{file}: {where}: moving points only on segment roots")
                    dof = coord_names.index(f"{mv['coordinate']}_{s}")
                    for axis, key in enumerate(("x_m", "y_m")):
                        splines.append((dof, np.asarray(mv["knots_rad"], float),
                                        _simm_spline(mv["knots_rad"], mv[key])))
                        spl[axis] = len(splines) - 1
                pts.append((sseg, xy[0], xy[1], z, cond_dof, lo, hi, *spl))
            mus_adr.append(len(pts))
    nknot = max((len(k) for _, k, _ in splines), default=2)
    nspl = max(len(splines), 1)
    spl_knots = np.zeros((nspl, nknot))
    spl_coef = np.zeros((nspl, nknot - 1, 4))
    spl_nknot = np.full(nspl, 2, np.int64)
    spl_dof = np.zeros(nspl, np.int64)
    for i, (dof, knots, coef) in enumerate(splines):
        n = len(knots)
        spl_knots[i, :n] = knots
        spl_knots[i, n:] = knots[-1]
        spl_coef[i, : n - 1] = coef
        spl_nknot[i] = n
        spl_dof[i] = dof

    # contact
    cnt = _require(src, "contact", "", file)
    unknown = sorted(set(cnt) - {"ground", "foot", "transition_velocity_m_per_s", "spheres"})
    if unknown:
        raise ModelError(f"{file}: contact.{unknown[0]}: unknown key; accepted: ground, foot, "
                         "transition_velocity_m_per_s, spheres")
    sph_seg, sph_leg, sph_pos, sph_r, sph_names = [], [], [], [], []
    for li, s in enumerate(sides):
        for sp in cnt["spheres"]:
            sseg, xy, _, _ = point_in_seg(f"{sp['body']}_{s}", sp["location_m"],
                                          f"contact.spheres[{sp['name']}]")
            sph_seg.append(sseg)
            sph_leg.append(li)
            sph_pos.append(xy)
            sph_r.append(float(sp["radius_m"]))
            sph_names.append(f"{sp['name']}_{s}")

    # joint limits
    lim = [[], [], [], [], [], []]
    for s in sides:
        for jl in _require(src, "joint_limits", "", file):
            deg = math.pi / 180.0
            lim[0].append(coord_names.index(f"{jl['coordinate']}_{s}"))
            lim[1].append(jl["lower_deg"] * deg)
            lim[2].append(jl["upper_deg"] * deg)
            lim[3].append(jl["stiffness_Nm_per_deg"] / deg)
            lim[4].append(jl["damping_Nm_s_per_deg"] / deg)
            lim[5].append(jl["transition_deg"] * deg)

    # initial state
    init = _require(src, "initial_state", "", file)
    q0 = np.zeros(nq)
    u0 = np.zeros(nq)
    for key, arr in (("positions", q0), ("speeds", u0)):
        for cname, v in init.get(key, {}).items():
            if cname not in coord_names:
                raise ModelError(f"{file}: initial_state.{key}.{cname}: unknown coordinate; "
                                 f"accepted: {', '.join(coord_names)}")
            arr[coord_names.index(cname)] = float(v)

    col = lambda k: np.array([r[k] for r in mus_rows], float)  # noqa: E731
    hc = hunt_crossley_pair(_material(cnt, "ground", file), _material(cnt, "foot", file))
    arrays = ModelArrays(
        gravity=float(src["gravity_m_per_s2"]),
        seg_parent=seg_parent_a, seg_dof=seg_dof_a, seg_joint=np.array(seg_joint, float),
        seg_jspl=np.array(seg_jspl, np.int64).reshape(nseg, 2),
        seg_com=com, seg_mass=mass, seg_inertia=inertia, seg_anc=seg_anc,
        seg_common=seg_common, dof_seg=dof_seg,
        dof_anc=dof_anc, dof_nanc=dof_nanc,
        leg_dofs=leg_dofs.astype(np.int64), leg_foot_seg=leg_foot_seg.astype(np.int64),
        leg_thigh_seg=leg_thigh_seg.astype(np.int64), head_pos=np.asarray(head_pos, float),
        mus_leg=np.array([r["leg"] for r in mus_rows], np.int64),
        mus_fmax=col("fmax"), mus_lopt=col("lopt"), mus_lts=col("lts"), mus_width=col("width"),
        mus_eps_t=col("eps_t"), mus_eps_m=col("eps_m"), mus_kpe=col("kpe"), mus_vmax=col("vmax"),
        **{k: np.zeros(0) for k in ("mus_inv_lopt", "mus_inv_lts", "mus_inv_vscale",
                                    "mus_inv_eps_t", "mus_pe_rate", "mus_pe_inv_den",
                                    "mus_lm_min", "mus_lm_max")},
        fl_inv_width=0.0, fv_inv_af=0.0, fv_b=0.0,
        mus_pt_adr=np.array(mus_adr, np.int64),
        pt_seg=np.array([p[0] for p in pts], np.int64),
        pt_pos=np.array([p[1:4] for p in pts], float),
        pt_cond_dof=np.array([p[4] for p in pts], np.int64),
        pt_cond_range=np.array([p[5:7] for p in pts], float),
        pt_spline=np.array([p[7:9] for p in pts], np.int64),
        pt_len_prev=np.zeros(0),
        spl_dof=spl_dof, spl_knots=spl_knots, spl_nknot=spl_nknot, spl_coef=spl_coef,
        tau_act=float(mm["activation_time_constant_s"]),
        tau_deact=float(mm["deactivation_time_constant_s"]),
        act_min=float(mm["min_activation"]), fl_width=float(mm["active_force_length_width"]),
        fv_af=float(mm["force_velocity_curvature"]), fv_flen=float(mm["max_eccentric_force"]),
        fiber_damping=float(mm["fiber_damping"]),
        cos_penn_min=sincos(float(mm["max_pennation_angle_rad"]))[1],
        sph_seg=np.array(sph_seg, np.int64), sph_leg=np.array(sph_leg, np.int64),
        sph_pos=np.array(sph_pos, float), sph_radius=np.array(sph_r, float),
        **hc.model_arrays(),
        cnt_vt=float(_require(cnt, "transition_velocity_m_per_s", "contact", file)),
        lim_dof=np.array(lim[0], np.int64), lim_lower=np.array(lim[1], float),
        lim_upper=np.array(lim[2], float), lim_stiffness=np.array(lim[3], float),
        lim_damping=np.array(lim[4], float), lim_transition=np.array(lim[5], float),
        pelvis_ref=np.asarray(seg_of_com(bodies[0], seg_of), float),
    )
    arrays = derive_muscle_constants(arrays)
    arrays = arrays._replace(pt_len_prev=fixed_path_lengths(arrays))
    seg_display = [n.replace("talus", "foot").replace("pelvis", "pelvis_torso")
                   for n in seg_names]
    return Model(
        name=str(src.get("name", "model")), source=src, arrays=arrays,
        coordinate_names=coord_names, segment_names=seg_display, muscle_names=mus_names,
        muscle_abbreviations=mus_abbr, sphere_names=sph_names, initial_positions=q0,
        initial_speeds=u0, path=file,
    )


def seg_of_com(body: dict, seg_of: dict) -> np.ndarray:
    """Centre of mass of one OpenSim body in its segment's frame."""
    _, off, rot = seg_of[body["name"]]
    return off + rot @ np.asarray(body["com_m"], float)


def default_model_path() -> Path:
    """The shipped Ong 2019 model file."""
    return Path(__file__).resolve().parents[2] / "config" / "model" / "ong2019.yaml"
