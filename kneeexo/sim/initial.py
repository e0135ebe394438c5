"""Initial states: parameter offsets and placement on the ground."""

from __future__ import annotations

import numpy as np

from kneeexo.model.contact import _contact_forces
from kneeexo.model.skeleton import forward_kinematics
from kneeexo.model.spec import Model


def vertical_contact_force(model: Model, q: np.ndarray) -> float:
    """Total static (zero-velocity) vertical ground force at pose q [N]."""
    m = model.arrays
    s = forward_kinematics(model.arrays, q)
    tau = np.zeros(model.nq)
    sph = np.zeros((m.sph_seg.shape[0], 3))
    grf = np.zeros((2, 3))
    _contact_forces(m, s.seg_cs, s.seg_org, np.zeros_like(s.seg_vel), np.zeros(s.seg_omega.size),
                    s.seg_dr, tau, sph, grf)
    return float(grf[:, 1].sum())


def place_on_ground(model: Model, q: np.ndarray, load_fraction: float) -> np.ndarray:
    """Copy of q with pelvis_ty set so the static ground force is load_fraction x weight.

    SCONE's `initial_load` (0.5 in the Ong re-implementation): the model starts slightly
    pressed into the ground instead of dropping onto it.
    """
    target = load_fraction * model.total_mass * model.arrays.gravity
    q = np.array(q, float)
    lo, hi = q[1] - 0.5, q[1] + 0.5
    q[1] = hi
    while vertical_contact_force(model, q) > 0.0:  # raise until the feet are clear
        hi += 0.5
        q[1] = hi
    for _ in range(100):
        q[1] = 0.5 * (lo + hi)
        if vertical_contact_force(model, q) > target:
            lo = q[1]
        else:
            hi = q[1]
    q[1] = 0.5 * (lo + hi)
    return q


def apply_offsets(model: Model, values: dict[str, float]) -> tuple[np.ndarray, np.ndarray]:
    """Initial positions and speeds plus the `<coordinate>.offset` / `<coordinate>_u.offset`
    parameters (SCONE initial_state_offset)."""
    q = model.initial_positions.copy()
    qd = model.initial_speeds.copy()
    for j, name in enumerate(model.coordinate_names):
        q[j] += values.get(f"{name}.offset", 0.0)
        qd[j] += values.get(f"{name}_u.offset", 0.0)
    return q, qd
