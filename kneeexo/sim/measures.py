"""Objective measures accumulated inside the compiled loop (no per-step Python).

Metabolic energy: Wang et al. 2012 (ACM TOG 31(4)) muscle energy model as implemented in
SCONE (`measure_type = Wang2012`): per muscle, activation heat m f_a(u), maintenance heat
m g(l~) f_m(a), shortening heat max(0, 0.25 F (-v)) and positive mechanical work
max(0, F_active (-v)), with f_a = 40 lam sin(pi/2 u) + 133 (1 - lam)(1 - cos(pi/2 u)),
f_m = 74 lam sin(pi/2 a) + 111 (1 - lam)(1 - cos(pi/2 a)) [W/kg], g(l~) = 0.5 (l~ < 0.5),
l~ (0.5 <= l~ < 1), 3 - 2 l~ (1 <= l~ < 1.5), 0 otherwise; muscle mass m = Fmax / sigma *
rho * lopt with sigma = 0.25 MPa, rho = 1059.7 kg/m^3 (SCONE defaults); slow-twitch ratios
lam per muscle (Ong re-implementation values); basal rate 1.51 W/kg x body mass ("gross").
The energy rate is evaluated every `every` steps and held in between (the activations change
on a 10 ms scale; 4 steps = 1.7 ms), which keeps the 36 trigonometric calls off most steps.

Head stability (Ong 2019): squared head accelerations beyond +-0.25 g horizontally and
+-0.5 g vertically ([DR] HeadStabilityX / Y), integrated over time.
Joint limits ("injury", [DR]): squared joint-limit (ligament) torque, integrated over time.

Speed window: the centre-of-mass x position and time at `speed_start_step` are kept, so the
average speed can be measured over the steady part of the walk (after the start-up transient,
as SCONE's gait measure skips its initiation steps).

acc layout (ACC_*): energy [J], head x and y penalties [(m/s^2)^2 s], limit torque^2
[N^2 m^2 s], integrated time [s], centre-of-mass x [m] and time [s] at the speed window start
(time -1 until reached).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from kneeexo.jit import kernel
from kneeexo.model.muscles import passive_force_length

ACC_ENERGY, ACC_HEAD_X, ACC_HEAD_Y, ACC_LIMIT, ACC_TIME, ACC_X_START, ACC_T_START = range(7)
N_ACC = 7
SPEED_WINDOW_START_S = 2.0  # the start-up transient skipped by the speed measure

SPECIFIC_TENSION_PA = 0.25e6   # SCONE Muscle::GetMass default
MUSCLE_DENSITY = 1059.7        # kg/m^3, SCONE
BASAL_W_PER_KG = 1.51          # Wang 2012 basal rate
# [DR] import/measures/measure.scone slow-twitch ratios (FACTS.md 3.2)
SLOW_TWITCH = {"hamstrings": 0.499, "bifemsh": 0.529, "glut_max": 0.55, "iliopsoas": 0.5,
               "rect_fem": 0.387, "vasti": 0.484, "gastroc": 0.546, "soleus": 0.759,
               "tib_ant": 0.721}
HEAD_LIMIT_X = 0.25 * 9.80665   # m/s^2
HEAD_LIMIT_Y = 0.5 * 9.80665


class MeasureArrays(NamedTuple):
    every: int                  # energy rate evaluated every this many steps
    speed_start_step: int       # step at which the speed window starts
    mus_mass: np.ndarray        # (nmus,) [kg]
    mus_slow: np.ndarray        # (nmus,) slow-twitch ratio
    basal_w: float              # [W]
    head_limit: np.ndarray      # (2,) [m/s^2]


def make_measures(model, every: int = 4, step_hz: int = 2400,
                  speed_start_s: float = SPEED_WINDOW_START_S) -> MeasureArrays:
    m = model.arrays
    mass = m.mus_fmax / SPECIFIC_TENSION_PA * MUSCLE_DENSITY * m.mus_lopt
    slow = np.array([SLOW_TWITCH.get(n[:-2], 0.5) for n in model.muscle_names])
    return MeasureArrays(every=int(every), speed_start_step=int(round(speed_start_s * step_hz)),
                         mus_mass=mass, mus_slow=slow,
                         basal_w=BASAL_W_PER_KG * model.total_mass,
                         head_limit=np.array([HEAD_LIMIT_X, HEAD_LIMIT_Y]))


@kernel(inline="always")
def _recruitment(x):
    """(sin(pi/2 x), 1 - cos(pi/2 x)) for x in [0, 1] (clamped), the fibre-type recruitment
    terms of Wang 2012. Taylor series to t^21 and t^22 (t = pi/2 x <= pi/2: truncation below
    1e-17): plain arithmetic, so the loop over the muscles vectorizes where the library's sin
    and cos would be 36 calls, and 1 - cos keeps its relative precision at small x.
    """
    t = 0.5 * math.pi * min(max(x, 0.0), 1.0)
    t2 = t * t
    s = 1.9572941063391263e-20
    s = s * t2 - 8.22063524662433e-18
    s = s * t2 + 2.8114572543455206e-15
    s = s * t2 - 7.647163731819816e-13
    s = s * t2 + 1.6059043836821613e-10
    s = s * t2 - 2.505210838544172e-08
    s = s * t2 + 2.7557319223985893e-06
    s = s * t2 - 0.0001984126984126984
    s = s * t2 + 0.008333333333333333
    s = s * t2 - 0.16666666666666666
    s = (s * t2 + 1.0) * t
    c = 8.896791392450574e-22
    c = c * t2 - 4.110317623312165e-19
    c = c * t2 + 1.5619206968586225e-16
    c = c * t2 - 4.779477332387385e-14
    c = c * t2 + 1.1470745597729725e-11
    c = c * t2 - 2.08767569878681e-09
    c = c * t2 + 2.755731922398589e-07
    c = c * t2 - 2.48015873015873e-05
    c = c * t2 + 0.001388888888888889
    c = c * t2 - 0.041666666666666664
    c = (c * t2 + 0.5) * t2
    return s, c


@kernel
def _energy_rate(m, me, u, act, lm, vm, fm):
    """Wang 2012 metabolic power [W] of all muscles plus the basal rate.

    Branch-free over the muscles (selects), so that the loop vectorizes.
    """
    e = me.basal_w
    for i in range(u.shape[0]):
        mass = me.mus_mass[i]
        lam = me.mus_slow[i]
        su, cu = _recruitment(u[i])
        sa, ca = _recruitment(act[i])
        fa = 40.0 * lam * su + 133.0 * (1.0 - lam) * cu
        fmn = 74.0 * lam * sa + 111.0 * (1.0 - lam) * ca
        lt = lm[i] / m.mus_lopt[i]
        g = 0.5 if lt < 0.5 else lt if lt < 1.0 else 3.0 - 2.0 * lt if lt < 1.5 else 0.0
        e += mass * (fa + g * fmn)
        # shortening heat and the positive work of the active part of the force
        f = fm[i]
        short = max(0.0, -vm[i])
        active = max(0.0, f - m.mus_fmax[i] * passive_force_length(
            lt, m.mus_pe_rate[i], m.mus_pe_inv_den[i])[0])
        e += 0.25 * f * short
        e += active * short
    return e


@kernel(inline="always")
def _accumulate(m, me, n, h, u, act, lm, vm, fm, head_acc, tau_lim, com, acc, rate):
    """Add one step's measures to acc; rate (1,) holds the last energy rate."""
    if n == 0:
        acc[ACC_T_START] = -1.0
    if n == me.speed_start_step:
        acc[ACC_X_START] = com[0]
        acc[ACC_T_START] = n * h
    if n % me.every == 0:
        rate[0] = _energy_rate(m, me, u, act, lm, vm, fm)
    acc[ACC_ENERGY] += rate[0] * h
    ex = abs(head_acc[0]) - me.head_limit[0]
    if ex > 0.0:
        acc[ACC_HEAD_X] += ex * ex * h
    ey = abs(head_acc[1]) - me.head_limit[1]
    if ey > 0.0:
        acc[ACC_HEAD_Y] += ey * ey * h
    t2 = 0.0
    for j in range(tau_lim.shape[0]):
        t2 += tau_lim[j] * tau_lim[j]
    acc[ACC_LIMIT] += t2 * h
    acc[ACC_TIME] += h
