"""MJCF (MuJoCo XML) of the same skeleton, generated from the model arrays.

MuJoCo is kneeexo's reference engine in tests and benchmarks (it is a test dependency only).
Bodies are the segments with their composite mass properties; the pelvis carries slide x,
slide y and hinge z joints (the planar root); each leg joint is a hinge about z. MuJoCo has no
coupled joint translation, so the reference uses the pin-knee variant of the model
(`Model.with_fixed_joint_centres`). Contact spheres and the ground plane are included for the
benchmark; tests of the multibody terms disable contact.
"""

from __future__ import annotations

from kneeexo.model.spec import Model


def _f(x) -> str:
    return repr(float(x))


def model_to_mjcf(model: Model, timestep: float = 1.0 / 2400, contact: bool = True) -> str:
    """An MJCF document string for `model` (its joint centres taken as fixed)."""
    m = model.arrays
    names = model.coordinate_names
    children: dict[int, list[int]] = {}
    for s, p in enumerate(m.seg_parent):
        children.setdefault(int(p), []).append(s)

    def inertial(s: int) -> str:
        izz = max(float(m.seg_inertia[s]), 1e-9)
        return (f'<inertial pos="{_f(m.seg_com[s, 0])} {_f(m.seg_com[s, 1])} 0" '
                f'mass="{_f(m.seg_mass[s])}" diaginertia="{_f(izz)} {_f(izz)} {_f(izz)}"/>')

    def spheres(s: int) -> str:
        out = []
        for k in range(m.sph_seg.shape[0]):
            if m.sph_seg[k] == s:
                out.append(f'<geom name="{model.sphere_names[k]}" type="sphere" '
                           f'size="{_f(m.sph_radius[k])}" '
                           f'pos="{_f(m.sph_pos[k, 0])} {_f(m.sph_pos[k, 1])} 0"/>')
        return "".join(out)

    def body(s: int) -> str:
        name = model.segment_names[s]
        if m.seg_parent[s] < 0:
            joints = ('<joint name="pelvis_tx" type="slide" axis="1 0 0"/>'
                      '<joint name="pelvis_ty" type="slide" axis="0 1 0"/>'
                      '<joint name="pelvis_tilt" type="hinge" axis="0 0 1"/>')
            pos = "0 0 0"
        else:
            joints = f'<joint name="{names[m.seg_dof[s]]}" type="hinge" axis="0 0 1"/>'
            pos = f"{_f(m.seg_joint[s, 0])} {_f(m.seg_joint[s, 1])} 0"
        inner = "".join(body(c) for c in children.get(s, []))
        return f'<body name="{name}" pos="{pos}">{joints}{inertial(s)}{spheres(s)}{inner}</body>'

    flag = "" if contact else '<flag contact="disable"/>'
    ground = ('<geom name="ground" type="plane" size="50 50 0.1" zaxis="0 1 0" '
              'pos="0 0 0"/>') if contact else ""
    return (
        '<mujoco model="kneeexo">'
        '<compiler angle="radian" inertiafromgeom="false"/>'
        f'<option timestep="{_f(timestep)}" gravity="0 {_f(-m.gravity)} 0" integrator="Euler">'
        f'{flag}</option>'
        f'<worldbody>{ground}{body(0)}</worldbody>'
        '</mujoco>'
    )
