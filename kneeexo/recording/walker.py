"""The planar walker drawn in 3-D: geometry from the model's own kinematics, logged as columns.

Positions are the model's ground frame (x forward, y up; ``ViewCoordinates.RIGHT_HAND_Y_UP``
makes z point at a viewer standing on the walker's right). The motion is planar; z only
separates the legs: each leg is drawn at its hip's lateral offset (+z right, -z left) and
each muscle path point at the z the model keeps for path lengths.

Segment poses come from ``kneeexo.model.skeleton.forward_kinematics`` (so the knee's
translating joint centre is the model's) and muscle paths from the engine's
``_muscle_geometry`` kernel, which also resolves the conditional (wrapping) path points.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import rerun as rr

from kneeexo.control.arrays import STATE_NAMES
from kneeexo.model.spec import Model
from kneeexo.recording.inputs import LEGS
from kneeexo.recording.rrd import _Stream

__all__ = [
    "GRF_SCALE_M_PER_N",
    "JOINT_NAMES",
    "STATE_COLORS",
    "WalkerFrames",
    "activation_colors",
    "log_walker",
    "walker_frames",
]

GRF_SCALE_M_PER_N = 1e-3  # arrow length: 1 m per 1000 N (body weight ~ 0.74 m)
JOINT_NAMES = tuple(f"{j}_{leg}" for leg in LEGS for j in ("hip", "knee", "ankle"))
ACTIVATION_LOW = np.array([40, 90, 255], float)   # blue at activation 0
ACTIVATION_HIGH = np.array([255, 30, 30], float)  # red at activation 1
# ES, MS, PS, S, LP; the last row is "unknown" (code -1: no state machine)
STATE_COLORS = np.array([[46, 204, 113], [26, 188, 156], [241, 196, 15], [155, 89, 182],
                         [52, 152, 219], [150, 150, 150]], np.uint8)
_BONE = {"r": (235, 235, 235), "l": (150, 150, 150), "": (235, 235, 235)}
_LOADED, _UNLOADED = (255, 140, 0), (120, 120, 120)
_STATE_Y = -0.12  # the state labels hang below the ground, under each ankle


@dataclass
class WalkerFrames:
    """World positions [m] of the walker's drawing, one row per sample."""

    joints: np.ndarray                 # (n, 6, 3) JOINT_NAMES
    segments: dict[str, np.ndarray]    # name -> (n, k, 3) line strip
    spheres: np.ndarray                # (n, nsph, 3) contact sphere centres
    sphere_radii: np.ndarray           # (nsph,)
    sphere_leg: np.ndarray             # (nsph,) 0 right, 1 left
    muscles: dict[str, np.ndarray]     # muscle -> (n, k, 3) path
    head: np.ndarray                   # (n, 3)
    leg_z: tuple[float, float]         # lateral offset of each leg
    dx: np.ndarray                     # (n,) x shift applied to all of the above

    def shifted(self, dx: np.ndarray | float, dy: float = 0.0) -> WalkerFrames:
        """A copy moved by ``dx`` (per sample or constant) along x and ``dy`` along y."""
        n = self.joints.shape[0]
        d = np.zeros((n, 1, 3))
        d[:, 0, 0] = np.broadcast_to(np.asarray(dx, float), (n,))
        d[:, 0, 1] = dy

        def mv(a: np.ndarray) -> np.ndarray:
            return a + d if a.ndim == 3 else a + d[:, 0]

        return WalkerFrames(mv(self.joints), {k: mv(v) for k, v in self.segments.items()},
                            mv(self.spheres), self.sphere_radii, self.sphere_leg,
                            {k: mv(v) for k, v in self.muscles.items()}, mv(self.head),
                            self.leg_z, self.dx + d[:, 0, 0])


def _hip_z(model: Model) -> float:
    try:
        return abs(float(model.source["leg_bodies"][0]["joint"]["location_in_parent_m"][2]))
    except (KeyError, IndexError, TypeError, ValueError):
        return 0.0835  # the Ong 2019 hip: 83.5 mm lateral of the pelvis origin


def _world(org: np.ndarray, cs: np.ndarray, local: np.ndarray) -> np.ndarray:
    """(n, 2) ground positions of a point ``local`` (2,) of a segment with poses org, cs."""
    c, s = cs[:, 0], cs[:, 1]
    return np.stack([org[:, 0] + c * local[0] - s * local[1],
                     org[:, 1] + s * local[0] + c * local[1]], axis=1)


def _fill_inactive(pts: np.ndarray, active: np.ndarray) -> np.ndarray:
    """Give inactive path points the position of a neighbouring active one (a zero-length
    piece draws nothing), so every frame of a muscle has the same number of points and the
    paths go to rerun as one dense (n, k, 3) array instead of n ragged ones."""
    out = pts.copy()
    ok = active.copy()
    k = pts.shape[1]
    for j in range(1, k):  # forward fill from the previous active point
        take = ~ok[:, j] & ok[:, j - 1]
        out[take, j] = out[take, j - 1]
        ok[:, j] |= take
    for j in range(k - 2, -1, -1):  # leading inactive points: from the next one
        take = ~ok[:, j] & ok[:, j + 1]
        out[take, j] = out[take, j + 1]
        ok[:, j] |= take
    return out


def walker_frames(model: Model, q: np.ndarray) -> WalkerFrames:
    """The walker's drawing for every row of ``q`` (n, nq) [rad; m for the pelvis]."""
    from kneeexo.model.muscles import _muscle_geometry
    from kneeexo.model.skeleton import forward_kinematics

    m = model.arrays
    q = np.ascontiguousarray(q, dtype=float)
    n, nq = q.shape
    nseg, nmus, npt = m.seg_parent.shape[0], m.mus_fmax.shape[0], m.pt_seg.shape[0]
    org = np.zeros((n, nseg, 2))
    cs = np.zeros((n, nseg, 2))
    pts = np.zeros((n, npt, 3))
    qd = np.zeros(nq)
    lmt, vmt, marm = np.zeros(nmus), np.zeros(nmus), np.zeros((nmus, nq))
    for i in range(n):
        s = forward_kinematics(m, q[i], qd)
        _muscle_geometry(m, q[i], qd, s.seg_cs, s.seg_org, s.seg_dr, lmt, vmt, marm, pts[i])
        org[i], cs[i] = s.seg_org, s.seg_cs

    hz = _hip_z(model)
    leg_z = (hz, -hz)

    def at(xy: np.ndarray, z: float) -> np.ndarray:
        return np.concatenate([xy, np.full((xy.shape[0], 1), z)], axis=1)

    segments: dict[str, np.ndarray] = {}
    joints = []
    head = at(_world(org[:, 0], cs[:, 0], m.head_pos), 0.0)
    hips = []
    for leg, (name, z) in enumerate(zip(LEGS, leg_z, strict=True)):
        thigh, foot = int(m.leg_thigh_seg[leg]), int(m.leg_foot_seg[leg])
        shank = int(m.seg_parent[foot])
        hip, knee, ankle = (at(org[:, s], z) for s in (thigh, shank, foot))
        sph = np.flatnonzero(m.sph_seg == foot)
        heel, toe = (at(_world(org[:, foot], cs[:, foot], m.sph_pos[k]), z)
                     for k in (sph[np.argmin(m.sph_pos[sph, 0])],
                               sph[np.argmax(m.sph_pos[sph, 0])]))
        segments[f"thigh_{name}"] = np.stack([hip, knee], axis=1)
        segments[f"shank_{name}"] = np.stack([knee, ankle], axis=1)
        segments[f"foot_{name}"] = np.stack([ankle, heel, toe, ankle], axis=1)
        joints += [hip, knee, ankle]
        hips.append(hip)
    hip_mid = 0.5 * (hips[0] + hips[1])
    segments["torso"] = np.stack([head, at(org[:, 0], 0.0), hip_mid], axis=1)
    segments["pelvis"] = np.stack(hips, axis=1)

    spheres = np.stack([at(_world(org[:, s], cs[:, s], m.sph_pos[k]), leg_z[int(m.sph_leg[k])])
                        for k, s in enumerate(m.sph_seg)], axis=1)
    zpt = np.asarray(m.pt_pos[:, 2], float)
    world = np.concatenate([pts[:, :, :2], np.broadcast_to(zpt, (n, npt))[:, :, None]], axis=2)
    active = pts[:, :, 2] > 0.5
    muscles = {}
    for i, name in enumerate(model.muscle_names):
        a, b = int(m.mus_pt_adr[i]), int(m.mus_pt_adr[i + 1])
        muscles[name] = _fill_inactive(world[:, a:b], active[:, a:b])
    return WalkerFrames(np.stack(joints, axis=1), segments, spheres,
                        np.asarray(m.sph_radius, float), np.asarray(m.sph_leg, int), muscles,
                        head, leg_z, np.zeros(n))


def activation_colors(activation: np.ndarray) -> np.ndarray:
    """(n, 3) uint8 colours of activations (n,): blue at 0 to red at 1, linear in between."""
    a = np.clip(np.asarray(activation, float), 0.0, 1.0)[:, None]
    return np.rint((1.0 - a) * ACTIVATION_LOW + a * ACTIVATION_HIGH).astype(np.uint8)


def state_label(leg: str, code: int) -> str:
    return f"{leg}: {STATE_NAMES[code] if 0 <= code < len(STATE_NAMES) else '?'}"


def _ones(n: int, k: int = 1) -> np.ndarray:
    return np.full(n, k, dtype=np.int64)


def log_walker(
    stream: _Stream,
    root: str,
    index: rr.TimeColumn | Sequence[rr.TimeColumn],
    frames: WalkerFrames,
    activation: np.ndarray,
    grf: np.ndarray,
    leg_state: np.ndarray,
    muscle_names: Sequence[str],
) -> None:
    """Log the walker under ``root`` with one row per sample of ``index`` (one timeline, or
    several of the same length).

    ``activation`` (n, nmus), ``grf`` (n, 2, [fx, fy, cop_x]) and ``leg_state`` (n, 2) are
    the file's series at the same samples as ``frames``.
    """
    n = frames.joints.shape[0]
    for name, strip in frames.segments.items():
        side = name.rsplit("_", 1)[-1] if name.endswith(("_r", "_l")) else ""
        stream.static(f"{root}/segments/{name}",
                      rr.LineStrips3D.from_fields(colors=[_BONE[side]], radii=[0.012]))
        stream.columns(f"{root}/segments/{name}", index,
                       rr.LineStrips3D.columns(strips=strip).partition(_ones(n)))
    stream.static(f"{root}/joints", rr.Points3D.from_fields(
        radii=[0.022], colors=[(255, 255, 255)], labels=list(JOINT_NAMES), show_labels=False))
    stream.columns(f"{root}/joints", index, rr.Points3D.columns(
        positions=frames.joints.reshape(-1, 3)).partition(_ones(n, len(JOINT_NAMES))))

    for j, name in enumerate(muscle_names):
        stream.static(f"{root}/muscles/{name}", rr.LineStrips3D.from_fields(radii=[0.007]))
        stream.columns(f"{root}/muscles/{name}", index, rr.LineStrips3D.columns(
            strips=frames.muscles[name], colors=activation_colors(activation[:, j]),
        ).partition(_ones(n)))

    for leg, (name, z) in enumerate(zip(LEGS, frames.leg_z, strict=True)):
        mine = np.flatnonzero(frames.sphere_leg == leg)
        loaded = grf[:, leg, 1] > 0.0
        colors = np.where(loaded[:, None], _LOADED, _UNLOADED).astype(np.uint8)
        stream.static(f"{root}/contact/{name}", rr.Ellipsoids3D.from_fields(
            half_sizes=np.repeat(frames.sphere_radii[mine, None], 3, axis=1),
            fill_mode="MajorWireframe"))
        stream.columns(f"{root}/contact/{name}", index, rr.Ellipsoids3D.columns(
            centers=frames.spheres[:, mine].reshape(-1, 3),
            colors=np.repeat(colors, len(mine), axis=0),
        ).partition(_ones(n, len(mine))))

        # GRF arrow at the centre of pressure; no arrow (an empty row) while unloaded
        k = np.flatnonzero(loaded)
        origins = np.column_stack([grf[k, leg, 2] + frames.dx[k], np.zeros(k.size),
                                   np.full(k.size, z)])
        vectors = np.column_stack([grf[k, leg, 0], grf[k, leg, 1], np.zeros(k.size)])
        stream.static(f"{root}/grf/{name}", rr.Arrows3D.from_fields(
            colors=[(255, 200, 0)], radii=[0.01]))
        stream.columns(f"{root}/grf/{name}", index, rr.Arrows3D.columns(
            origins=origins, vectors=GRF_SCALE_M_PER_N * vectors).partition(loaded.astype(int)))

        codes = leg_state[:, leg].astype(int)
        color_rows = np.where((codes >= 0) & (codes < len(STATE_NAMES)), codes, -1)
        ankle = frames.joints[:, JOINT_NAMES.index(f"ankle_{name}")]
        where = np.column_stack([ankle[:, 0], np.full(n, _STATE_Y - 0.08 * leg), ankle[:, 2]])
        stream.static(f"{root}/state/{name}", rr.Points3D.from_fields(radii=[0.02],
                                                                      show_labels=True))
        stream.columns(f"{root}/state/{name}", index, rr.Points3D.columns(
            positions=where, colors=STATE_COLORS[color_rows],
            labels=[state_label(name, c) for c in codes]).partition(_ones(n)))
