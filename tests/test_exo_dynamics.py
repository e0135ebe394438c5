"""Two-link exoskeleton dynamics: structure of D, C, g; energy; compiled kernel vs NumPy twin."""

from __future__ import annotations

import numpy as np
import pytest

from kneeexo.data import normative_gait
from kneeexo.exo import DesiredGait, ExoParams, run_tracking
from kneeexo.exo._kernel import _terms
from kneeexo.exo.dynamics import (
    coriolis_matrix,
    forward_dynamics,
    gravity_vector,
    inverse_dynamics,
    kinetic_energy,
    mass_matrix,
    potential_energy,
)

P = ExoParams()  # paper Table 1
RNG = np.random.default_rng(20240605)


def _states(n: int = 50) -> list[tuple[np.ndarray, np.ndarray]]:
    q = RNG.uniform(-np.pi, np.pi, size=(n, 2))
    qd = RNG.uniform(-10.0, 10.0, size=(n, 2))  # rad/s, beyond gait speeds (knee ~ 7 rad/s)
    return list(zip(q, qd, strict=True))


def test_table1_coefficients() -> None:
    # Paper eq. 11's coefficient 0.4 is m2 l1 lc2 (not m2 l1 l2 = 0.8, the eq. 10 typo).
    a, b, d = P.inertia_constants()
    assert b == pytest.approx(0.4)
    assert d == pytest.approx(0.2 + 4.0 * 0.25**2)
    assert a == pytest.approx(0.32 + 8.0 * 0.2**2 + 0.2 + 4.0 * (0.4**2 + 0.25**2))


def test_mass_matrix_symmetric_positive_definite() -> None:
    for q, _ in _states(200):
        D = mass_matrix(P, q)
        assert np.array_equal(D, D.T)
        # det D = a d - d^2 - b^2 cos^2 q2 >= a d - d^2 - b^2 > 0 for Table 1; 1e-3 is far below
        # the smallest eigenvalue (~0.15 kg m^2) and only guards against a sign error.
        assert np.linalg.eigvalsh(D).min() > 1e-3


def test_ddot_minus_2c_is_skew_symmetric() -> None:
    eps = 1e-6  # central difference: truncation ~eps^2 * |D'''| ~ 1e-12, round-off ~1e-16/eps
    for q, qd in _states():
        Ddot = (mass_matrix(P, q + eps * qd) - mass_matrix(P, q - eps * qd)) / (2.0 * eps)
        N = Ddot - 2.0 * coriolis_matrix(P, q, qd)
        assert np.max(np.abs(N + N.T)) < 1e-7 * (1.0 + np.max(np.abs(N)))


def test_coriolis_matches_lagrangian() -> None:
    # C qd = Ddot qd - 1/2 d/dq (qd^T D qd): skew-symmetry alone does not pin C qd down.
    eps = 1e-6
    for q, qd in _states():
        Ddot = (mass_matrix(P, q + eps * qd) - mass_matrix(P, q - eps * qd)) / (2.0 * eps)
        grad_t = np.array([
            (kinetic_energy(P, q + eps * e, qd) - kinetic_energy(P, q - eps * e, qd)) / (2 * eps)
            for e in np.eye(2)
        ])
        expected = Ddot @ qd - grad_t
        got = coriolis_matrix(P, q, qd) @ qd
        assert np.allclose(got, expected, rtol=1e-6, atol=1e-6)


def test_gravity_is_potential_gradient() -> None:
    eps = 1e-5  # V ~ 30 J: central-difference error ~eps^2 V ~ 3e-9 relative to |g| ~ 20 N m
    for q, _ in _states():
        fd = np.array([
            (potential_energy(P, q + eps * e) - potential_energy(P, q - eps * e)) / (2 * eps)
            for e in np.eye(2)
        ])
        g = gravity_vector(P, q)
        assert np.linalg.norm(g - fd) <= 1e-6 * np.linalg.norm(g) + 1e-9


def test_knee_sign_convention() -> None:
    # Thigh vertical, knee flexed 30 deg (shank swung backward): gravity extends the knee, so
    # holding it takes a positive (flexion) torque m2 g lc2 sin 30 deg.
    q = np.array([0.0, np.deg2rad(30.0)])
    assert gravity_vector(P, q)[1] == pytest.approx(4.0 * 9.80665 * 0.25 * 0.5)
    # Flexing the knee lifts the shank: V rises, and more so with the thigh forward.
    assert potential_energy(P, q) > potential_energy(P, np.zeros(2))


def test_inverse_forward_dynamics_roundtrip() -> None:
    for q, qd in _states():
        qdd = RNG.normal(size=2) * 50.0
        tau = inverse_dynamics(P, q, qd, qdd)
        assert np.allclose(forward_dynamics(P, q, qd, tau), qdd, rtol=1e-10, atol=1e-9)


def test_compiled_terms_match_numpy_twin() -> None:
    p = P.as_array()
    work = np.empty(7)
    for q, qd in _states():
        v = RNG.normal(size=2)
        _terms(p, q[0], q[1], qd[0], qd[1], v[0], v[1], work)
        D = mass_matrix(P, q)
        assert np.allclose(work[:3], [D[0, 0], D[0, 1], D[1, 1]], rtol=1e-14, atol=1e-14)
        assert np.allclose(work[3:5], coriolis_matrix(P, q, qd) @ v, rtol=1e-13, atol=1e-13)
        assert np.allclose(work[5:], gravity_vector(P, q), rtol=1e-13, atol=1e-13)


def _swing_energy_drift(step_s: float) -> float:
    desired = DesiredGait.from_normative(normative_gait(), cycle_s=1.0)  # unused: no control
    x0 = np.array([np.deg2rad(60.0), np.deg2rad(40.0), 1.0, -2.0])
    r = run_tracking(P, desired, (0.0, 0.0), None, n_cycles=5, step_max_s=step_s, x0=x0,
                     feedforward=False)
    E = np.array([kinetic_energy(P, q, qd) + potential_energy(P, q)
                  for q, qd in zip(r.q, r.qd, strict=True)])
    E_rest = potential_energy(P, np.zeros(2))
    return float(np.max(np.abs(E - E[0])) / (E[0] - E_rest))


def test_unactuated_swing_conserves_energy() -> None:
    # 5 s free swing of the compiled RK4 rollout. RK4's energy error is O(h^4): ~2e-11 measured
    # at h = 1 ms, so 1e-9 leaves a 50x margin yet fails at once for a wrong C or g (O(1) drift).
    drift_1ms = _swing_energy_drift(1e-3)
    assert drift_1ms < 1e-9
    # The drift is integration error, not model error: halving h shrinks it ~16x (order 4).
    assert drift_1ms / _swing_energy_drift(5e-4) > 8.0
