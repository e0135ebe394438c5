"""Foot-ground contact: a passive drop settles at body weight; the force law against its closed
form and against OpenSim's HuntCrossleyForce."""

from __future__ import annotations

import math

import numpy as np
import pytest

from kneeexo.control.arrays import constant
from kneeexo.sim.run import initial_state, simulate
from tests.conftest import opensim_quiet

ANKLE = 0.1  # rad of dorsiflexion: leans the rigid body forward over the feet


def _statue(model):
    """Passive model whose joint-limit springs hold a standing pose (hip, knee 0, ankle 0.1).

    A rigid statue cannot stand on the model's soft feet: the six spheres' support gives about
    200 N m/rad against its m g h of about 700 N m/rad, so it topples within 3 s. Its pelvis
    gets an inertia of 1e5 kg m^2, which slows the toppling to a time constant of about 14 s
    and leaves the vertical settling (mass, contact) untouched.
    """
    m = model.arrays
    m = m._replace(seg_inertia=np.where(np.arange(m.seg_inertia.shape[0]) == 0, 1.0e5,
                                        m.seg_inertia))
    stiff = model.with_muscle_changes({})
    n = m.lim_dof.shape[0]
    pose = np.array([ANKLE if model.coordinate_names[j].startswith("ankle") else 0.0
                     for j in m.lim_dof])
    stiff.arrays = m._replace(lim_lower=pose, lim_upper=pose.copy(),
                              lim_stiffness=np.full(n, 3000.0), lim_damping=np.full(n, 30.0),
                              lim_transition=np.full(n, 1e-4))
    return stiff


def test_passive_drop_settles_with_grf_equal_to_body_weight(model):
    statue = _statue(model)
    ctrl = constant(model.nmus, 0.0)
    q0 = np.zeros(model.nq)
    q0[1] = 0.98  # feet about 3 cm above the ground
    q0[2] = -ANKLE  # feet level
    q0[[5, 8]] = ANKLE
    s = initial_state(statue, ctrl, q=q0, qd=np.zeros(model.nq), activation=0.01)
    res = simulate(statue, ctrl, duration_s=4.0, record_hz=200, fall_height_fraction=0.0,
                   state=s)
    assert res.status == 0
    r = res.recording
    late = r.time >= 3.0
    fy = r.grf[late, :, 1].sum(axis=1)
    weight = model.total_mass * model.arrays.gravity
    assert fy.mean() == pytest.approx(weight, rel=0.01)
    # settling: the body rocks on its compliant feet (about 1 Hz, damped only by contact
    # dissipation and friction creep); the rocking decays and both feet carry load
    early = (r.time >= 0.5) & (r.time < 1.5)
    assert np.abs(r.qd[late, 1]).max() < 0.5 * np.abs(r.qd[early, 1]).max()
    assert (r.grf[late, 0, 1] > 0.2 * weight).all() and (r.grf[late, 1, 1] > 0.2 * weight).all()


# ---------------------------------------------------------------------------------------------
# Hunt-Crossley as Simbody computes it: closed form and OpenSim itself

def _one_sphere(model, radius, ground=None, foot=None):
    """The model's arrays with a single contact sphere at the pelvis origin (a ball on a
    planar joint), optionally with other ground and foot materials."""
    from kneeexo.model.spec import ContactMaterial, hunt_crossley_pair

    m = model.arrays
    if ground is not None:
        hc = hunt_crossley_pair(ContactMaterial(*ground), ContactMaterial(*foot))
        m = m._replace(**hc.model_arrays())
    return m._replace(sph_seg=np.zeros(1, np.int64), sph_leg=np.zeros(1, np.int64),
                      sph_pos=np.zeros((1, 2)), sph_radius=np.array([radius]))


def _kneeexo_ball(m, nq, depth, vx, vy, tilt, omega):
    """(fx, fy, moment about the ground origin) of the contact kernel on the ball."""
    from kneeexo.model.contact import _contact_forces
    from kneeexo.model.skeleton import forward_kinematics

    q = np.zeros(nq)
    qd = np.zeros(nq)
    q[1], q[2] = m.sph_radius[0] - depth, tilt
    qd[0], qd[1], qd[2] = vx, vy, omega
    s = forward_kinematics(m, q, qd)
    tau = np.zeros(nq)
    _contact_forces(m, s.seg_cs, s.seg_org, s.seg_vel, s.seg_omega, s.seg_dr, tau,
                    np.zeros((1, 3)), np.zeros((2, 3)))
    # tau[2] is the moment about the pelvis origin, the ball's centre (0, R - d)
    return tau[0], tau[1], tau[2] - q[1] * tau[0]


def _contact_parameters_xml(name, mat):
    keys = ("stiffness", "dissipation", "static_friction", "dynamic_friction",
            "viscous_friction")
    fields = "".join(f"<{k}>{v!r}</{k}>" for k, v in zip(keys, mat, strict=True))
    return (f"<HuntCrossleyForce::ContactParameters><geometry>{name}</geometry>{fields}"
            "</HuntCrossleyForce::ContactParameters>")


def _opensim_ball(tmp, radius, depth, vx, vy, tilt, omega, ground, foot, vt):
    """The same ball in OpenSim: ContactSphere on a PlanarJoint body over a ContactHalfSpace,
    one HuntCrossleyForce with one ContactParameters per surface (as an .osim file writes
    them; the Python API does not wrap that class); returns (fx, fy, moment z about the ground
    origin) on the ball. OpenSim's record values are those of the force the ball exerts
    (their signs are flipped here) and its moment is about the ground origin (checked: a
    sliding ball's record moment is its friction times d/2, the force point's depth)."""
    osim = opensim_quiet()

    osm = osim.Model()
    body = osim.Body("ball", 1.0, osim.Vec3(0), osim.Inertia(0.01))
    osm.addBody(body)
    osm.addJoint(osim.PlanarJoint("free", osm.getGround(), osim.Vec3(0), osim.Vec3(0), body,
                                  osim.Vec3(0), osim.Vec3(0)))
    osm.addContactGeometry(osim.ContactHalfSpace(osim.Vec3(0), osim.Vec3(0, 0, -math.pi / 2),
                                                 osm.getGround(), "platform"))
    osm.addContactGeometry(osim.ContactSphere(radius, osim.Vec3(0), body, "sphere"))
    force = osim.HuntCrossleyForce()
    force.setName("contact")
    force.setStiffness(1.0)  # a placeholder set, replaced in the file below
    force.addGeometry("platform")
    force.addGeometry("sphere")
    force.setTransitionVelocity(vt)
    osm.addForce(force)
    osm.finalizeConnections()
    path = tmp / "ball.osim"
    osm.printToXML(str(path))
    text = path.read_text()
    a = text.index("<HuntCrossleyForce::ContactParameters>")
    b = text.index("</HuntCrossleyForce::ContactParameters>") + len(
        "</HuntCrossleyForce::ContactParameters>")
    path.write_text(text[:a] + _contact_parameters_xml("platform", ground)
                    + _contact_parameters_xml("sphere", foot) + text[b:])
    osm = osim.Model(str(path))
    state = osm.initSystem()
    coords = osm.getCoordinateSet()
    force = osm.getForceSet().get("contact")
    rows = []
    for depth_i, vx_i, vy_i, tilt_i, omega_i in zip(depth, vx, vy, tilt, omega, strict=True):
        for i, (pos, vel) in enumerate(((tilt_i, omega_i), (0.0, vx_i),
                                        (radius - depth_i, vy_i))):
            coords.get(i).setValue(state, pos, False)
            coords.get(i).setSpeedValue(state, vel)
        osm.realizeDynamics(state)
        v = force.getRecordValues(state)
        rows.append((-v.get(0), -v.get(1), -v.get(5)))
    return rows


DR_MATERIAL = (5.0e5, 1.0, 0.8, 0.8, 0.0)  # [DR] stiffness, dissipation, mu_s, mu_d, mu_v


def test_hertz_force_has_simbodys_closed_form(model):
    # k = 5e5 Pa on both surfaces, R = 0.05 m, d = 1 cm, at rest: s = (5e5)^(2/3) / 2 and
    # f = 4/3 s d sqrt(R s d) = 52.70 N (../shared GUIDE, "Facts found in review")
    s = 0.5 * 5.0e5 ** (2.0 / 3.0)
    expected = 4.0 / 3.0 * s * 0.01 * math.sqrt(0.05 * s * 0.01)
    assert expected == pytest.approx(52.70, abs=0.01)
    m = _one_sphere(model, 0.05)
    fx, fy, _ = _kneeexo_ball(m, model.nq, 0.01, 0.0, 0.0, 0.0, 0.0)
    assert (fx, fy) == (0.0, pytest.approx(expected, rel=1e-12))


# Unequal materials: a stiffer ground (SCONE's H0918v3 value) with other friction and damping,
# and the paper's model's own (equal) materials.
MATERIALS = [
    (DR_MATERIAL, DR_MATERIAL),
    ((5.0e6, 0.5, 0.9, 0.6, 0.2), (5.0e5, 1.5, 0.7, 0.5, 0.1)),
]


@pytest.mark.parametrize(("ground", "foot"), MATERIALS)
def test_contact_force_equals_opensim_hunt_crossley(model, ground, foot, tmp_path):
    # Over depths up to 5 cm, approach and separation speeds (+1.2 m/s up: f < 0, no force),
    # slips in both directions across the transition speed,
    # tilted and spinning balls (the force point lies below the ball's centre, so the moment
    # checks where the force acts). Both evaluate the same closed-form expressions in double
    # precision: agreement to 1e-9 relative (1e-9 N absolute near zero) leaves room only for
    # round-off.
    radius, vt = 0.05, 0.1
    m = _one_sphere(model, radius, ground, foot)
    m = m._replace(cnt_vt=vt)
    rng = np.random.default_rng(7)
    cases = [(d, vx, vy) for d in (0.0005, 0.004, 0.01, 0.03, 0.05)
             for vx in (-0.6, -0.04, 0.0, 0.07, 0.4) for vy in (-1.2, -0.2, 0.0, 0.3, 1.2)]
    depth, vx, vy = (np.array(c) for c in zip(*cases, strict=True))
    tilt, omega = rng.uniform(-1.0, 1.0, len(cases)), rng.uniform(-3.0, 3.0, len(cases))
    theirs = _opensim_ball(tmp_path, radius, depth, vx, vy, tilt, omega, ground, foot, vt)
    for k, ref in enumerate(theirs):
        ours = _kneeexo_ball(m, model.nq, depth[k], vx[k], vy[k], tilt[k], omega[k])
        assert ours == pytest.approx(ref, rel=1e-9, abs=1e-9), cases[k]


def test_quiet_standing_carries_body_weight_by_the_closed_form(model):
    from kneeexo.model.skeleton import _com, forward_kinematics
    from kneeexo.sim.initial import quiet_standing, static_contact

    q = quiet_standing(model)
    sph, depth = static_contact(model, q)
    s = model.arrays.cnt_stiffness
    radius = model.arrays.sph_radius
    # every sphere touches and carries 4/3 s d sqrt(R s d) at rest
    assert (depth > 0).all()
    np.testing.assert_allclose(sph[:, 1], 4.0 / 3.0 * s * depth * np.sqrt(radius * s * depth),
                               rtol=1e-12)
    weight = model.total_mass * model.arrays.gravity
    assert sph[:, 1].sum() == pytest.approx(weight, rel=1e-9)
    com = np.zeros(4)
    k = forward_kinematics(model.arrays, q)
    _com(model.arrays, k.seg_cs, k.seg_org, k.seg_vel, k.seg_omega, com)
    assert (sph[:, 1] * sph[:, 2]).sum() / sph[:, 1].sum() == pytest.approx(com[0], abs=1e-9)
    # the model's soft feet (5e5 Pa) sink by centimetres, not millimetres (docs/contact.md)
    assert depth.min() > 0.01 and depth.max() < 0.04


@pytest.mark.parametrize(("edit", "message"), [
    (lambda c: c["foot"].update(stifness_Pa=1.0), "contact.foot.stifness_Pa: unknown key"),
    (lambda c: c["ground"].pop("dissipation_s_per_m"),
     "contact.ground.dissipation_s_per_m: missing"),
    (lambda c: c["foot"].update(stiffness_Pa=0.0), "contact.foot: stiffness must be > 0"),
    (lambda c: c.update(stiffness_Pa=5e5), "contact.stiffness_Pa: unknown key"),
])
def test_contact_materials_in_the_model_file_are_checked(model, edit, message):
    import copy

    from kneeexo.model.spec import ModelError, build_model

    src = copy.deepcopy(model.source)
    edit(src["contact"])
    with pytest.raises(ModelError, match=message):
        build_model(src, "ong2019.yaml")
