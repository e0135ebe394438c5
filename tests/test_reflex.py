"""Reflex controller data: structure, parameter files, delays."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from kneeexo.control.arrays import n_channels
from kneeexo.control.params import ParameterError, read_parameters, write_parameters
from kneeexo.control.reflex import build_reflex, load_structure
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
    c = ctrl._replace(**{f: getattr(ctrl, f)[keep] for f in ctrl._fields
                         if f.startswith("law_")}, u_min=-10.0, u_max=10.0)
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
