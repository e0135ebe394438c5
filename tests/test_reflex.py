"""Reflex controller data: structure, parameter files, delays."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from kneeexo.control.arrays import law_tables, n_channels, select_laws
from kneeexo.control.params import ParameterError, read_parameters, write_parameters
from kneeexo.control.reflex import build_reflex, load_structure, reflex_layout
from kneeexo.control.reflex_kernel import _reflex

ROOT = Path(__file__).resolve().parents[1]
STRUCTURE = ROOT / "config" / "controller" / "ong2019.yaml"
PARAMS = ROOT / "config" / "controller" / "ong2019_init.par"


def _structure(model):
    return load_structure(STRUCTURE, [n[:-2] for n in model.muscle_names[:9]])


def test_ong_structure_has_90_free_parameters(model):
    st = _structure(model)
    ps = read_parameters(PARAMS)
    assert len(st.parameter_names()) == 74  # 4 thresholds + 27 constants + 43 gains
    assert len(ps) == 90  # + 16 initial-state offsets
    assert set(st.parameter_names()) <= set(ps.names)


def test_parameter_file_round_trip_and_errors(tmp_path):
    ps = read_parameters(PARAMS)
    out = tmp_path / "copy.par"
    write_parameters(out, ps, header="copy")
    back = read_parameters(out)
    assert back.names == ps.names
    assert np.array_equal(back.value, ps.value) and np.array_equal(back.upper, ps.upper)
    bad = tmp_path / "bad.par"
    bad.write_text("a 5.0 0.1 0.0 1.0\n")
    with pytest.raises(ParameterError, match="bad.par:1: a: value 5.0 outside"):
        read_parameters(bad)


def test_a_step_in_a_sensed_length_appears_exactly_one_delay_later(model):
    st = _structure(model)
    values = read_parameters(PARAMS).as_dict()
    ctrl = build_reflex(model, st, values, 2400)
    nmus = model.nmus
    ta = model.muscle_index("tib_ant_r")
    # only the swing-state TA length reflex: keep that law, put the right leg in swing
    keep = [k for k in range(ctrl.law_target.size)
            if ctrl.law_target[k] == ta and ctrl.law_kind[k] == 2 and ctrl.law_mask[k] == 8]
    assert len(keep) == 1
    c = select_laws(ctrl, keep)._replace(u_min=-10.0, u_max=10.0)
    delay = int(c.law_delay[0])
    assert delay == round(0.020 * 2400)  # TA crosses the ankle only: 20 ms
    sens = np.zeros((c.nbuf, n_channels(nmus)))
    leg = np.array([3, 3])
    u = np.zeros(nmus)
    kl, l0 = c.law_gain[0], c.law_offset[0]
    step_at = 100
    outputs = []
    for n in range(step_at + 2 * delay):
        _reflex(c, model.arrays, n, sens, leg, u)
        outputs.append(u[ta])
        sens[n % c.nbuf, nmus + ta] = 1.5 if n >= step_at else 0.5  # logged after the law
    outputs = np.array(outputs)
    low, high = kl * max(0.5 - l0, 0.0), kl * (1.5 - l0)
    first_high = int(np.argmax(outputs > low + 1e-12))
    assert first_high == step_at + delay
    assert outputs[first_high] == pytest.approx(high)


def _sm_controller(model):
    values = read_parameters(PARAMS).as_dict()
    values.update(stance_load_threshold=0.1, swing_load_threshold=0.3, landing_threshold=0.2,
                  late_stance_threshold=-0.05)
    return build_reflex(model, _structure(model), values, 2400)


@pytest.mark.parametrize(
    ("state", "load", "foot_x", "expected"),
    [
        # LP -> ES once loaded above the stance threshold; that heel strike ahead of the
        # other foot moves the other leg from MS to PS in the same step
        ((4, 1), (0.05, 0.9), (0.3, -0.2), (4, 1)),
        ((4, 1), (0.15, 0.9), (0.3, -0.2), (0, 2)),
        # ES -> MS when the foot passes behind the late-stance threshold (x < -0.05 L)
        ((0, 3), (0.9, 0.0), (-0.01, 0.2), (0, 3)),
        ((0, 3), (0.9, 0.0), (-0.06, 0.2), (1, 3)),
        # MS -> PS when the other leg lands ahead (loaded, this foot behind it)
        ((1, 4), (0.9, 0.05), (-0.2, 0.3), (1, 4)),
        ((1, 0), (0.9, 0.2), (-0.2, 0.3), (2, 0)),
        # PS -> S when unloaded to the swing threshold
        ((2, 0), (0.35, 0.9), (-0.3, 0.1), (2, 0)),
        ((2, 0), (0.3, 0.9), (-0.3, 0.1), (3, 0)),
        # S -> LP when the foot is ahead of the pelvis by the landing threshold, unloaded
        ((3, 1), (0.0, 0.9), (0.1, -0.1), (3, 1)),
        ((3, 1), (0.0, 0.9), (0.25, -0.1), (4, 1)),
        # first check (unknown state), SCONE's initial states: a loaded leg behind the loaded
        # other one starts in PS, the other in ES
        ((-1, -1), (0.9, 0.9), (-0.2, 0.3), (2, 0)),
        # loaded with the other unloaded: MS behind the late-stance threshold; unloaded: LP
        # ahead of the landing threshold, else S
        ((-1, -1), (0.9, 0.0), (-0.1, 0.3), (1, 4)),
        ((-1, -1), (0.0, 0.9), (0.1, -0.1), (3, 1)),
        ((-1, -1), (0.0, 0.9), (0.1, 0.0), (3, 0)),
    ],
)
def test_gait_state_transitions_fire_on_their_conditions(model, state, load, foot_x, expected):
    from kneeexo.control.reflex_kernel import _gait_state_update

    c = _sm_controller(model)
    L = c.leg_length
    leg = np.array(state, np.int64)
    # thresholds are in leg lengths: scale the scripted foot positions by L
    _gait_state_update(c, np.array(load), np.array(foot_x) * L, leg)
    assert tuple(leg) == expected


def test_laws_give_their_documented_outputs(model):
    """Each law kind on known delayed inputs (constant, force, length, velocity, PD)."""
    values = read_parameters(PARAMS).as_dict()
    ctrl = build_reflex(model, _structure(model), values, 2400)
    nmus = model.nmus
    nbuf = ctrl.nbuf
    sens = np.zeros((nbuf, n_channels(nmus)))
    sens[:, :nmus] = 0.4           # F / Fmax
    sens[:, nmus:2 * nmus] = 1.2   # lM / lopt
    sens[:, 2 * nmus:3 * nmus] = 0.1  # vM / (vmax lopt)
    sens[:, 3 * nmus] = -0.2       # pelvis tilt
    sens[:, 3 * nmus + 1] = 0.5    # its rate
    for k in range(ctrl.law_target.size):
        one = select_laws(ctrl, [k])._replace(u_min=-100.0, u_max=100.0)
        st = int(np.log2(one.law_mask[0] & -one.law_mask[0]))  # a state where it is active
        u = np.zeros(nmus)
        _reflex(one, model.arrays, 200, sens, np.array([st, st]), u)
        g, x0, g2 = one.law_gain[0], one.law_offset[0], one.law_gain2[0]
        kind = one.law_kind[0]
        expected = {0: g, 1: g * (0.4 - x0), 2: g * (1.2 - x0), 3: g * (0.1 - x0),
                    4: g * (x0 - (-0.2)) - g2 * 0.5}[int(kind)]
        if one.law_positive[0] and kind in (1, 2, 3):
            expected = max(expected, 0.0)
        assert u[one.law_target[0]] == pytest.approx(expected, abs=1e-12)
        assert np.count_nonzero(u) <= 1


def test_a_kept_layout_builds_the_controller_law_tables_builds(model):
    """build_reflex with the layout an optimization keeps (kneeexo.control.reflex_layout)
    against law_tables, the reference for the per-leg, per-state tables, over random
    parameter values: every array bit for bit, and the same as without a kept layout."""
    st = _structure(model)
    ps = read_parameters(PARAMS)
    layout = reflex_layout(model, st, 2400)
    rng = np.random.default_rng(5)
    for _ in range(5):
        x = np.clip(ps.value + 0.5 * ps.std * rng.standard_normal(len(ps)), ps.lower, ps.upper)
        values = ps.as_dict(x)
        kept = build_reflex(model, st, values, 2400, layout)
        fresh = build_reflex(model, st, values, 2400)
        ref = law_tables(kept.law_target, kept.law_mask, kept.law_kind, kept.law_gain,
                         kept.law_leg, model.nmus)
        for name, a in ref.items():
            assert getattr(kept, name).tobytes() == a.tobytes(), name
        for name in kept._fields:
            a, b = np.asarray(getattr(kept, name)), np.asarray(getattr(fresh, name))
            assert a.dtype == b.dtype and a.tobytes() == b.tobytes(), name
        # a controller changed by its user leaves the layout as it was
        kept.law_target[:] = -1
        assert np.all(layout.target >= 0)


def test_a_task_rebuilds_its_layout_when_its_step_rate_changes(model):
    """The layout a GaitTask keeps follows its model, structure and step rate (the delays
    are in steps), so a task changed in place does not reuse a stale one."""
    from kneeexo.optim.objective import GaitTask

    task = GaitTask(model, _structure(model), read_parameters(PARAMS))
    first = task.reflex_layout()
    assert task.reflex_layout() is first
    task.step_hz = 1200
    assert np.array_equal(task.reflex_layout().delay, (first.delay / 2).round())
