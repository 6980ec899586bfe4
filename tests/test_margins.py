"""Tests of pidsynth.analysis.margins.

References:
* python-control's ``stability_margins`` (polynomial method) on delay-free
  continuous and discrete loops;
* closed forms for loops with dead time (``k e^{-Ls}/s`` and FOPDT loops),
  solved independently in the test;
* the textbook chapter's example 5.3.3 (corrected values): ``K/(s(0.1s+1))``
  with ``K = 3.8019`` has PM = 70.3 deg and GM = inf; PM in [45, 50] deg needs
  ``K`` in about [10.95, 14.14];
* the textbook chapter's example 4.6.2: ``K z/((z-1)(z-0.368))`` reaches -1 at ``K = 2.736``;
* brute-force dense grids for the sensitivity peaks.
"""

from __future__ import annotations

import math

import control
import numpy as np
import pytest
from scipy.optimize import brentq

from pidsynth.analysis.margins import (
    LoopResponse,
    loop_response,
    sensitivity_peaks,
    stability_margins,
    stability_margins_of,
)
from pidsynth.controller.discretize import discretize_pid
from pidsynth.controller.gains import PIDGains
from pidsynth.errors import PlantError
from pidsynth.plant.lti import DiscretePlant, Plant


def _discrete_plant(sys) -> DiscretePlant:
    ss = control.ss(sys)
    return DiscretePlant(ss.A, ss.B, ss.C, ss.D, ss.dt, ("u",), ("y",), ("",), ("",), "test", "none")


def _close(a: float, b: float, rel: float = 1e-6) -> bool:
    if math.isinf(a) or math.isinf(b):
        return a == b
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    return abs(a - b) <= rel * max(abs(b), 1e-12)


# --------------------------------------------------------------------------- continuous vs python-control
CONTINUOUS = [
    pytest.param([3.8019], [0.1, 1, 0], id="seed-5.3.3-printed-K"),
    pytest.param([12.0], [0.1, 1, 0], id="seed-5.3.3-K12"),
    pytest.param([1.0], [0.02, 0.3, 1, 0], id="seed-5.3.2-Kp1"),
    pytest.param(
        [9.0 * 0.4443 * 0.1111, 9.0 * 0.4443, 9.0], [0.4443 * 0.02, 0.4443 * 0.3, 0.4443, 0, 0], id="seed-5.3.2-ZN-PID"
    ),
    pytest.param([4.0], [0.01, 0.17, 0.8, 1.0], id="three-lags"),
    pytest.param([1, 1], [1, 2, 3, 4, 0.5], id="fourth-order-unstable-loop"),
    pytest.param([2.0], [1.0, 0.2, 1.0], id="resonant"),
    pytest.param([10.0, 10.0], [1.0, 0.0, 0.0], id="double-integrator-lead"),
]


def test_phase_on_minus_180_everywhere_does_not_break():
    # 10/s^2 is real and negative at every frequency: |L| = 1 at w = sqrt(10) with PM = 0
    m = stability_margins(loop_response(Plant.from_tf([10.0], [1.0, 0.0, 0.0])))
    assert m.wcp == pytest.approx(math.sqrt(10.0), rel=1e-9)
    assert m.pm == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize(("num", "den"), CONTINUOUS)
def test_continuous_against_python_control(num, den):
    ref_gm, ref_pm, ref_sm, ref_wg, ref_wp, _ = control.stability_margins(control.tf(num, den))
    m = stability_margins(loop_response(Plant.from_tf(num, den)))
    assert _close(m.gm, float(ref_gm)), (m.gm, ref_gm)
    assert _close(m.pm, float(ref_pm)), (m.pm, ref_pm)
    assert _close(m.wcp, float(ref_wp)), (m.wcp, ref_wp)
    if math.isfinite(float(ref_gm)):
        assert _close(m.wcg, float(ref_wg)), (m.wcg, ref_wg)
    if math.isfinite(float(ref_sm)):
        assert _close(m.ms, 1.0 / float(ref_sm)), (m.ms, 1 / ref_sm)


@pytest.mark.parametrize("K", [3.8019, 10.95, 12.0, 14.14])
def test_seed_533_closed_form(K):
    # |L(jw)| = 1  <=>  0.01 w^4 + w^2 - K^2 = 0;  PM = 90 - atan(0.1 w) degrees; no phase crossover
    wc = math.sqrt((-1 + math.sqrt(1 + 0.04 * K**2)) / 0.02)
    pm = 90.0 - math.degrees(math.atan(0.1 * wc))
    m = stability_margins(loop_response(Plant.from_tf([K], [0.1, 1, 0])))
    assert m.wcp == pytest.approx(wc, rel=1e-9)
    assert m.pm == pytest.approx(pm, rel=1e-9)
    assert m.gm == math.inf and m.gm_db == math.inf and math.isnan(m.wcg)
    assert m.delay_margin == pytest.approx(math.radians(pm) / wc, rel=1e-9)


def test_seed_533_printed_gain_misses_target_band():
    # the textbook chapter's erratum: the printed K = 3.8019 gives PM about 70.3 deg, outside [45, 50]
    m = stability_margins(loop_response(Plant.from_tf([3.8019], [0.1, 1, 0])))
    assert m.pm == pytest.approx(70.3, abs=0.05)
    lo = stability_margins(loop_response(Plant.from_tf([10.95], [0.1, 1, 0])))
    hi = stability_margins(loop_response(Plant.from_tf([14.14], [0.1, 1, 0])))
    assert 49.9 <= lo.pm <= 50.1 and 44.9 <= hi.pm <= 45.1


def test_pid_loop_equals_python_control_product():
    plant = Plant.from_tf([4.0], [0.01, 0.17, 0.8, 1.0])
    g = PIDGains(kp=2.0, ki=2.0 / 0.7, kd=2.0 * 0.1429, tf=0.01)
    C = control.tf([g.kd + g.kp * g.tf, g.kp + g.ki * g.tf, g.ki], [g.tf, 1, 0])
    ref = control.stability_margins(C * control.tf([4.0], [0.01, 0.17, 0.8, 1.0]))
    m = stability_margins(loop_response(plant, g))
    assert m.gm == pytest.approx(ref[0], rel=1e-6)
    assert m.pm == pytest.approx(ref[1], rel=1e-6)
    assert m.ms == pytest.approx(1 / ref[2], rel=1e-6)
    assert m.wcp == pytest.approx(ref[4], rel=1e-6)


# --------------------------------------------------------------------------- closed forms with delays
@pytest.mark.parametrize(("k", "L"), [(1.0, 0.1), (2.0, 0.3), (0.5, 1.0), (50.0, 0.004)])
def test_integrator_with_delay_closed_form(k, L):
    # L(s) = k e^{-Ls}/s: |L| = k/w -> wcp = k; phase -90 - w L (rad->deg) -> PM = 90 - k L 180/pi;
    # phase crossovers at w L = pi/2 + 2 pi n with GM_n = w_n / k.
    m = stability_margins(loop_response(Plant.from_tf([k], [1, 0], delay=L)))
    assert m.wcp == pytest.approx(k, rel=1e-9)
    assert m.pm == pytest.approx(90.0 - math.degrees(k * L), rel=1e-9)
    assert m.wcg == pytest.approx(math.pi / (2 * L), rel=1e-9)
    assert m.gm == pytest.approx(math.pi / (2 * k * L), rel=1e-9)
    assert m.delay_margin == pytest.approx((math.pi / 2 - k * L) / k, rel=1e-9)
    for n in range(3):
        w_n = (math.pi / 2 + 2 * math.pi * n) / L
        assert m.all_phase_crossovers[n] == pytest.approx(w_n, rel=1e-9)
        assert m.all_gain_margins[n] == pytest.approx(w_n / k, rel=1e-9)


@pytest.mark.parametrize(("K", "T", "L"), [(2.0, 1.0, 0.2), (5.0, 0.5, 0.05), (1.5, 2.0, 1.0)])
def test_fopdt_closed_form(K, T, L):
    # L(s) = K e^{-Ls}/(Ts+1): |L| = 1 at w = sqrt(K^2-1)/T, PM = 180 - atan(wT) - wL (deg);
    # phase crossover where atan(wT) + wL = pi, GM = sqrt(1 + (wT)^2)/K.
    wc = math.sqrt(K**2 - 1) / T
    pm = 180.0 - math.degrees(math.atan(wc * T) + wc * L)
    w180 = brentq(lambda w: math.atan(w * T) + w * L - math.pi, 1e-9, 10 * math.pi / L)
    gm = math.sqrt(1 + (w180 * T) ** 2) / K
    m = stability_margins(loop_response(Plant.from_tf([K], [T, 1], delay=L)))
    assert m.wcp == pytest.approx(wc, rel=1e-9)
    assert m.pm == pytest.approx(pm, rel=1e-9)
    assert m.wcg == pytest.approx(w180, rel=1e-9)
    assert m.gm == pytest.approx(gm, rel=1e-9)
    assert m.gm_db == pytest.approx(20 * math.log10(gm), rel=1e-9)


def test_negative_static_gain_phase_crossover_at_dc():
    # L = -0.5/(s+1) is real and negative at w = 0: GM = 2 there (python-control gives the same)
    m = stability_margins(loop_response(Plant.from_tf([-0.5], [1, 1])))
    ref = control.stability_margins(control.tf([-0.5], [1, 1]))
    assert m.gm == pytest.approx(ref[0]) and m.wcg == 0.0
    assert m.pm == math.inf and math.isnan(m.wcp)
    assert m.ms == pytest.approx(2.0)


# --------------------------------------------------------------------------- discrete loops
@pytest.mark.parametrize("K", [0.5, 1.0, 2.0])
def test_seed_462_gain_margin_at_nyquist(K):
    # K z/((z-1)(z-0.368)) at z = -1 equals -K/2.736 (2.736 = 2 * 1.368), so GM = 2.736/K at w = pi/T
    T = 0.1
    sys = control.tf([K, 0], [1, -1.368, 0.368], T)
    m = stability_margins(loop_response(_discrete_plant(sys)))
    assert m.gm == pytest.approx((1 + 1) * (1 + 0.368) / K, rel=1e-9)
    assert m.wcg == pytest.approx(math.pi / T, rel=1e-12)
    ref = control.stability_margins(sys)
    assert m.pm == pytest.approx(ref[1], rel=1e-6)
    assert m.wcp == pytest.approx(ref[4], rel=1e-6)
    assert m.ms == pytest.approx(1 / ref[2], rel=1e-6)


SAMPLED = [
    pytest.param([2.0], [1.0, 1.0], 0.0, PIDGains(kp=1.0, ki=1.0), 0.1, id="PI-first-order"),
    pytest.param([2.0], [1.0, 1.0], 0.2, PIDGains(kp=1.0, ki=1.0), 0.1, id="PI-first-order-2-sample-delay"),
    pytest.param(
        [1.0],
        [0.02, 0.3, 1.0, 0.0],
        0.0,
        PIDGains(kp=9.0, ki=9 / 0.4443, kd=9 * 0.1111, tf=0.01),
        0.005,
        id="seed-5.3.2-ZN-PID",
    ),
    pytest.param([5.0], [1.0, 1.0, 0.0], 0.0, PIDGains(kp=0.1), 0.05, id="seed-5.4.1-P"),
]


@pytest.mark.filterwarnings("ignore:stability_margins. Falling back:UserWarning")
@pytest.mark.parametrize(("num", "den", "delay", "gains", "dt"), SAMPLED)
def test_sampled_data_loop_against_python_control(num, den, delay, gains, dt):
    # python-control reference: ZOH plant, whole-sample delay z^-d, controller by its own c2d(tustin)
    steps = round(delay / dt)
    Pz = control.c2d(control.tf(num, den), dt, "zoh") * control.tf([1], [1] + [0] * steps, dt)
    if gains.kd:
        Cs = control.tf([gains.kd + gains.kp * gains.tf, gains.kp + gains.ki * gains.tf, gains.ki], [gains.tf, 1, 0])
    elif gains.ki:
        Cs = control.tf([gains.kp, gains.ki], [1, 0])
    else:
        Cs = control.tf([gains.kp], [1])
    Cz = control.c2d(Cs, dt, "tustin")
    Lz = Cz * Pz
    method = "frd" if steps else "best"
    _, ref_pm, ref_sm, _, ref_wp, _ = control.stability_margins(Lz, method=method)
    # python-control's margins miss a phase crossover exactly at z = -1 (w = pi/T), where a
    # real-coefficient L is always real; add it by hand and apply its min |log GM| rule.
    gms, ws = control.stability_margins(Lz, returnall=True, method=method)[0::3]
    candidates = [float(g) for g, w in zip(np.atleast_1d(gms), np.atleast_1d(ws)) if w > 0]
    at_nyquist = complex(Lz(-1.0))
    if at_nyquist.real < 0:
        candidates.append(1 / abs(at_nyquist))
    ref_gm = min(candidates, key=lambda g: abs(math.log(g))) if candidates else math.inf
    m = stability_margins(loop_response(Plant.from_tf(num, den, delay=delay), gains, dt=dt))
    rel = 1e-6 if not steps else 1e-4  # python-control falls back to its interpolated FRD method
    assert m.gm == pytest.approx(float(ref_gm), rel=rel)
    assert m.pm == pytest.approx(float(ref_pm), rel=rel)
    assert m.wcp == pytest.approx(float(ref_wp), rel=rel)
    assert m.ms == pytest.approx(1 / float(ref_sm), rel=rel)


def test_fractional_delay_matches_continuous_phase_at_low_frequency():
    # ZOH adds about wT/2 of lag; a sampled loop with a fractional delay must approach the
    # continuous loop's crossover as T -> 0 (both delays exact).
    plant = Plant.from_tf([2.0], [1.0, 1.0], delay=0.237)
    g = PIDGains(kp=0.8, ki=1.2)
    cont = stability_margins(loop_response(plant, g))
    samp = stability_margins(loop_response(plant, g, dt=0.001))
    assert samp.wcp == pytest.approx(cont.wcp, rel=1e-3)
    assert samp.pm == pytest.approx(cont.pm - math.degrees(cont.wcp * 0.001 / 2), abs=0.05)


def test_recurrence_frequency_response_matches_python_control_c2d():
    g = PIDGains(kp=2.0, ki=3.0, kd=0.4, tf=0.05)
    dt = 0.01
    rec = discretize_pid(g, dt, "tustin")
    Cs = control.tf([g.kd + g.kp * g.tf, g.kp + g.ki * g.tf, g.ki], [g.tf, 1, 0])
    Cz = control.c2d(Cs, dt, "tustin")
    w = np.logspace(-2, math.log10(math.pi / dt) - 0.01, 50)
    ours = rec.frequency_response(w)
    ref = Cz(np.exp(1j * w * dt))
    np.testing.assert_allclose(ours, ref, rtol=1e-9)
    # 2-DOF: the setpoint path uses br (b = 0.5, c = 0 changes it, not the feedback path)
    rec2 = discretize_pid(g.with_(b=0.5, c=0.0), dt, "tustin")
    np.testing.assert_allclose(rec2.frequency_response(w), ref, rtol=1e-9)
    assert not np.allclose(rec2.frequency_response(w, path="r"), ref)


# --------------------------------------------------------------------------- sensitivity peaks
@pytest.mark.parametrize(
    ("plant", "gains"),
    [
        (Plant.from_tf([1.0], [1.0, 0.1, 4.0]), PIDGains(kp=0.5, ki=1.0)),
        (Plant.from_tf([2.0], [1.0, 1.0], delay=0.3), PIDGains(kp=1.2, ki=1.5, kd=0.1, tf=0.02)),
        (Plant.from_tf([1.0], [0.02, 0.3, 1.0, 0.0]), PIDGains(kp=9.0, ki=20.0, kd=1.0, tf=0.01)),
    ],
)
def test_peaks_against_brute_force_grid(plant, gains):
    loop = loop_response(plant, gains)
    m = stability_margins(loop)
    w = np.concatenate([np.logspace(-3, 3, 400_001)])
    L = plant.frequency_response(w)[0, 0] * gains.frequency_response(w)
    s = 1 / np.abs(1 + L)
    t = np.abs(L) / np.abs(1 + L)
    assert m.ms == pytest.approx(s.max(), rel=1e-6) and m.ms >= s.max() * (1 - 1e-12)
    assert m.mt == pytest.approx(t.max(), rel=1e-6) and m.mt >= t.max() * (1 - 1e-12)
    assert m.w_ms == pytest.approx(w[np.argmax(s)], rel=1e-3)
    peaks = sensitivity_peaks(loop)
    assert (peaks.ms, peaks.mt) == pytest.approx((m.ms, m.mt), rel=1e-12)


def test_integrating_loop_mt_limit_is_one():
    # T -> 1 as w -> 0 for an integrating loop with small bandwidth peak
    m = stability_margins(loop_response(Plant.from_tf([0.1], [1, 0])))
    assert m.mt == pytest.approx(1.0) and m.w_mt == 0.0


def test_unrefined_grid_is_close():
    loop = loop_response(Plant.from_tf([2.0], [1.0, 1.0], delay=0.2), PIDGains(kp=1.0, ki=1.0))
    fine = stability_margins(loop)
    rough = stability_margins(loop, refine=False, points=4000)
    assert rough.pm == pytest.approx(fine.pm, abs=0.05)
    assert rough.gm == pytest.approx(fine.gm, rel=1e-3)
    assert rough.ms == pytest.approx(fine.ms, rel=1e-3)


# --------------------------------------------------------------------------- channels, errors
def test_mimo_channel_selection():
    # 2x2 plant [[1/(s+1), 0.5/(s+2)], [0.2/(s+3), 2/(s^2+s+1)]] as one state-space model
    blocks = [
        control.ss(control.tf(n, d))
        for n, d in [([1.0], [1.0, 1.0]), ([0.5], [1.0, 2.0]), ([0.2], [1.0, 3.0]), ([2.0], [1.0, 1.0, 1.0])]
    ]
    G = control.append(*blocks)  # inputs/outputs 0..3 diagonal; sum pairs with fixed matrices
    G = control.ss(
        G.A,
        G.B @ np.array([[1, 0], [0, 1], [1, 0], [0, 1]]),
        np.array([[1, 1, 0, 0], [0, 0, 1, 1]]) @ G.C,
        np.zeros((2, 2)),
    )
    plant = Plant.from_control(G)
    g = PIDGains(kp=1.0, ki=0.5)
    m = stability_margins(loop_response(plant, g, output=1, input=1))
    ref = stability_margins(loop_response(Plant.from_tf([2.0], [1.0, 1.0, 1.0]), g))
    assert m.pm == pytest.approx(ref.pm, rel=1e-9) and m.wcp == pytest.approx(ref.wcp, rel=1e-9)


def test_margins_as_dict():
    m = stability_margins(loop_response(Plant.from_tf([1.0], [1, 0], delay=0.1)))
    d = m.as_dict()
    assert d["pm"] == m.pm and d["all_phase_crossovers"][0] == m.all_phase_crossovers[0]


@pytest.mark.parametrize(
    ("build", "error", "match"),
    [
        (lambda: LoopResponse(lambda w: w, None, (1.0, 0.5)), ValueError, "omega_range"),
        (lambda: LoopResponse(lambda w: w, -1.0, (0.1, 1.0)), ValueError, "dt must be None"),
        (lambda: loop_response(Plant.from_tf([1], [1, 1]), output=1), PlantError, "does not exist"),
        (
            lambda: loop_response(_discrete_plant(control.tf([1], [1, -0.5], 0.1)), dt=0.2),
            PlantError,
            "sample time 0.1",
        ),
        (lambda: discretize_pid(PIDGains(kp=1.0), 0.1).frequency_response([1.0], path="u"), ValueError, "path must be"),
    ],
)
def test_bad_input(build, error, match):
    with pytest.raises(error, match=match):
        build()


def test_margins_of_several_loops_polished_together_equal_each_loop_alone():
    # three loops of different kinds: dead time, a lightly damped lag, a sampled loop
    loops = [
        loop_response(Plant.from_tf([1.0], [1.0, 1.0], delay=1.0), PIDGains(kp=0.4, ki=0.3)),
        loop_response(Plant.from_tf([1.0], [0.01, 0.2, 1.0], delay=1.0), PIDGains(kp=0.5, ki=0.4, kd=0.1, tf=0.1)),
        loop_response(Plant.from_tf([1.0], [1.0, 1.0], delay=1.0), PIDGains(kp=0.4, ki=0.3), dt=0.1),
    ]
    calls = []

    def together(omega, which):
        calls.append(omega.size)
        out = np.empty(omega.shape, dtype=complex)
        for i, loop in enumerate(loops):
            out[which == i] = loop(omega[which == i])
        return out

    shared = stability_margins_of(loops, evaluate=together)
    for loop, m in zip(loops, shared):
        alone = stability_margins(loop)
        assert m.all_gain_crossovers == pytest.approx(alone.all_gain_crossovers, rel=1e-9)
        assert m.all_phase_crossovers == pytest.approx(alone.all_phase_crossovers, rel=1e-9)
        assert m.pm == pytest.approx(alone.pm, rel=1e-9)
        assert m.gm == pytest.approx(alone.gm, rel=1e-9)
        assert m.ms == pytest.approx(alone.ms, rel=1e-12)
        assert m.mt == pytest.approx(alone.mt, rel=1e-12)
    # the searches of all loops share their evaluations: about as many calls as the longest search alone
    alone_calls = []
    for loop in loops:
        own: list[int] = []

        def counting(omega, which, loop=loop, own=own):
            own.append(omega.size)
            return loop(omega)

        stability_margins_of([loop], evaluate=counting)
        alone_calls.append(len(own))
    assert len(calls) < sum(alone_calls)
    assert len(calls) <= max(alone_calls) + 2
