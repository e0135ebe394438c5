"""Two-link planar leg (thigh + shank with the exoskeleton) hanging from a fixed hip.

Coordinates (derived here, not transcribed from the paper's eqs. 10-12):

* x forward, y up, gravity -g along y; the hip joint is the fixed origin.
* q1 = hip angle of the thigh from the downward vertical, FLEXION positive (thigh swings forward).
* q2 = knee angle relative to the thigh, FLEXION positive, exactly the gait data's
  ``knee_flexion_deg`` (shank rotates backward). The shank's absolute angle from the downward
  vertical is therefore phi2 = q1 - q2.
* Generalised forces tau = (tau1, tau2) are positive in the direction of q: hip flexion and knee
  flexion torques. The gait data's internal moments are EXTENSION positive, so
  tau = -moment (see ``kneeexo.exo.desired.DesiredGait``).

Positions: knee = l1 (sin q1, -cos q1); shank centre of mass = knee + lc2 (sin phi2, -cos phi2).
I1, I2 are the segment inertias about their own centres of mass (Table 1).

With a = I1 + m1 lc1^2 + I2 + m2 (l1^2 + lc2^2), b = m2 l1 lc2, d = I2 + m2 lc2^2:

    D(q) = [[a + 2 b cos q2, -(d + b cos q2)],
            [-(d + b cos q2),  d            ]]
    C(q, qd) = b sin q2 [[-qd2, -(qd1 - qd2)],
                         [ qd1,  0          ]]        (Christoffel symbols of D)
    V(q) = -g (m1 lc1 + m2 l1) cos q1 - g m2 lc2 cos(q1 - q2)
    g(q) = dV/dq = [g (m1 lc1 + m2 l1) sin q1 + g m2 lc2 sin(q1 - q2),  -g m2 lc2 sin(q1 - q2)]

    D(q) qdd + C(q, qd) qd + g(q) = tau

This is the textbook two-link arm (Spong, Hutchinson & Vidyasagar, "Robot Modeling and Control",
sec. 7.4) with its relative angle q2_std = -q2: D = S D_std S, C = S C_std S, S = diag(1, -1). Its
coupling term is 2 l1 lc2 cos q2 (the paper's eq. 10 prints l2; eq. 11's 0.4 = m2 l1 lc2 confirms
lc2), and the Coriolis matrix is chosen so that Ddot - 2C is skew-symmetric.
"""

from __future__ import annotations

import numpy as np

from kneeexo.exo.types import STANDARD_GRAVITY, ExoParams

__all__ = [
    "STANDARD_GRAVITY",
    "ExoParams",
    "coriolis_matrix",
    "forward_dynamics",
    "gravity_vector",
    "inverse_dynamics",
    "kinetic_energy",
    "mass_matrix",
    "potential_energy",
]


def mass_matrix(p: ExoParams, q: np.ndarray) -> np.ndarray:
    """D(q) [kg m^2], shape (2, 2)."""
    a, b, d = p.inertia_constants()
    c2 = np.cos(q[1])
    off = -(d + b * c2)
    return np.array([[a + 2.0 * b * c2, off], [off, d]])


def coriolis_matrix(p: ExoParams, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """C(q, qd) [kg m^2/s], shape (2, 2); C qd are the Coriolis and centrifugal torques."""
    _, b, _ = p.inertia_constants()
    hs = b * np.sin(q[1])
    return hs * np.array([[-qd[1], -(qd[0] - qd[1])], [qd[0], 0.0]])


def gravity_vector(p: ExoParams, q: np.ndarray) -> np.ndarray:
    """g(q) = dV/dq [N m], shape (2,)."""
    grav = p.gravity_m_per_s2
    s12 = np.sin(q[0] - q[1])
    k1 = grav * (p.thigh_mass_kg * p.thigh_com_m + p.shank_mass_kg * p.thigh_length_m)
    k2 = grav * p.shank_mass_kg * p.shank_com_m
    return np.array([k1 * np.sin(q[0]) + k2 * s12, -k2 * s12])


def potential_energy(p: ExoParams, q: np.ndarray) -> float:
    """V(q) [J], zero at the hip height (so the hanging rest pose has the minimum, negative V)."""
    grav = p.gravity_m_per_s2
    k1 = grav * (p.thigh_mass_kg * p.thigh_com_m + p.shank_mass_kg * p.thigh_length_m)
    k2 = grav * p.shank_mass_kg * p.shank_com_m
    return float(-k1 * np.cos(q[0]) - k2 * np.cos(q[0] - q[1]))


def kinetic_energy(p: ExoParams, q: np.ndarray, qd: np.ndarray) -> float:
    """T = 1/2 qd^T D(q) qd [J]."""
    qd = np.asarray(qd, dtype=float)
    return float(0.5 * qd @ mass_matrix(p, q) @ qd)


def forward_dynamics(p: ExoParams, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """qdd [rad/s^2] from D qdd + C qd + g = tau."""
    rhs = np.asarray(tau, dtype=float) - coriolis_matrix(p, q, qd) @ qd - gravity_vector(p, q)
    return np.linalg.solve(mass_matrix(p, q), rhs)


def inverse_dynamics(
    p: ExoParams, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray
) -> np.ndarray:
    """tau [N m] along trajectories: q, qd, qdd of shape (2,) or (n, 2); returns the same shape."""
    single = np.ndim(q) == 1
    q, qd, qdd = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (q, qd, qdd))
    a, b, d = p.inertia_constants()
    c2, s2 = np.cos(q[:, 1]), np.sin(q[:, 1])
    d11, d12 = a + 2.0 * b * c2, -(d + b * c2)
    hs = b * s2
    cqd1 = hs * (-qd[:, 1] * qd[:, 0] - (qd[:, 0] - qd[:, 1]) * qd[:, 1])
    cqd2 = hs * qd[:, 0] ** 2
    grav = p.gravity_m_per_s2
    k1 = grav * (p.thigh_mass_kg * p.thigh_com_m + p.shank_mass_kg * p.thigh_length_m)
    k2 = grav * p.shank_mass_kg * p.shank_com_m
    s12 = np.sin(q[:, 0] - q[:, 1])
    tau1 = d11 * qdd[:, 0] + d12 * qdd[:, 1] + cqd1 + k1 * np.sin(q[:, 0]) + k2 * s12
    tau2 = d12 * qdd[:, 0] + d * qdd[:, 1] + cqd2 - k2 * s12
    out = np.stack([tau1, tau2], axis=1)
    return out[0] if single else out
