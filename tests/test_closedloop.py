"""Tests of pidsynth.analysis.closedloop.

References: python-control interconnections (``feedback``, series products,
``append``), built independently in each test from transfer functions;
the recurrence's own ``simulate`` (a direct evaluation of the difference
equation); hand formulas for the 2x2 loop gain with the other loop closed,
``L_1 = c1 (G11 - G12 c2 G21 / (1 + c2 G22))``.
"""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

from pidsynth.analysis.closedloop import (
    ClosedLoopResponse,
    continuous_closed_loop,
    discrete_closed_loop,
    input_sensitivity,
    loop_at_a_time,
    loop_response_with_others_closed,
    output_sensitivity,
    pid_realization,
    recurrence_realization,
    sampled_closed_loop,
)
from pidsynth.analysis.margins import loop_response, stability_margins
from pidsynth.controller.discretize import discretize_pid
from pidsynth.controller.gains import PIDGains
from pidsynth.errors import NotApplicableError, PlantError
from pidsynth.plant.lti import DiscretePlant, Plant

P_NUM, P_DEN = [2.0], [1.0, 3.0, 1.0]
GAINS = PIDGains(kp=2.0, ki=1.5, kd=0.3, tf=0.05)


def _pid_tf(g: PIDGains, weight_p: float = 1.0, weight_d: float = 1.0):
    """kp*wp + ki/s + kd*wd*s/(tf s + 1) as a python-control transfer function."""
    s = control.tf("s")
    c = g.kp * weight_p + g.ki / s if g.ki else control.tf([g.kp * weight_p], [1])
    if g.kd:
        c = c + g.kd * weight_d * s / (g.tf * s + 1)
    return control.minreal(c, verbose=False) if g.kd or g.ki else c


def _sorted(p):
    return np.sort_complex(np.asarray(p, dtype=complex))


# --------------------------------------------------------------------------- controller realisations
@pytest.mark.parametrize("method", ["tustin", "backward", "zoh", "forward", "matched"])
@pytest.mark.parametrize("weights", [(1.0, 1.0), (0.5, 0.0)])
def test_recurrence_realization_reproduces_the_difference_equation(method, weights):
    g = GAINS.with_(b=weights[0], c=weights[1])
    rec = discretize_pid(g, 0.02, method)
    real = recurrence_realization(rec)
    rng = np.random.default_rng(1)
    r, y = rng.normal(size=200), rng.normal(size=200)
    x = np.zeros(real.A.shape[0])
    u = np.empty(200)
    for k in range(200):
        v = np.array([r[k], y[k]])
        u[k] = (real.C @ x + real.D @ v)[0]
        x = real.A @ x + real.B @ v
    np.testing.assert_allclose(u, rec.simulate(r, y), rtol=1e-10, atol=1e-10)


def test_pid_realization_frequency_response():
    g = GAINS.with_(b=0.5, c=0.2)
    real = pid_realization(g)
    w = np.logspace(-2, 3, 30)
    s = 1j * w
    resp = np.array([(real.C @ np.linalg.solve(sk * np.eye(real.A.shape[0]) - real.A, real.B) + real.D)[0] for sk in s])
    np.testing.assert_allclose(resp[:, 0], g.kp * g.b + g.ki / s + g.kd * g.c * s / (g.tf * s + 1), rtol=1e-12)
    np.testing.assert_allclose(resp[:, 1], -(g.kp + g.ki / s + g.kd * s / (g.tf * s + 1)), rtol=1e-12)


def test_pid_realization_orders():
    assert pid_realization(PIDGains(kp=1.0)).A.shape == (0, 0)
    assert pid_realization(PIDGains(kp=1.0, ki=1.0)).A.shape == (1, 1)
    assert pid_realization(PIDGains(kp=1.0, ki=1.0, kd=0.1, tf=0.01)).A.shape == (2, 2)


# --------------------------------------------------------------------------- SISO, continuous
def test_siso_continuous_against_feedback():
    plant = Plant.from_tf(P_NUM, P_DEN)
    cl = continuous_closed_loop(plant, [GAINS], [(0, 0)])
    P = control.tf(P_NUM, P_DEN)
    C = _pid_tf(GAINS)
    T = control.feedback(C * P, 1)
    np.testing.assert_allclose(_sorted(cl.poles()), _sorted(control.poles(T)), rtol=1e-9)
    t = np.linspace(0.0, 10.0, 1001)
    resp = cl.simulate(np.ones((1, t.size)), t=t)
    np.testing.assert_allclose(resp.y[0], control.step_response(T, t).outputs, atol=1e-10)
    U = control.feedback(C, P)
    np.testing.assert_allclose(resp.u[0], control.step_response(U, t).outputs, atol=1e-9)
    # a load step at the plant input
    D = control.feedback(P, C)
    dist = cl.simulate(np.zeros((1, t.size)), np.ones((1, t.size)), t=t)
    np.testing.assert_allclose(dist.y[0], control.step_response(D, t).outputs, atol=1e-10)
    assert cl.is_stable() and cl.dt is None
    np.testing.assert_allclose(cl.dc_gain(), [[1.0]], atol=1e-12)


def test_two_dof_continuous_against_interconnection():
    g = GAINS.with_(b=0.5, c=0.0)
    plant = Plant.from_tf(P_NUM, P_DEN)
    cl = continuous_closed_loop(plant, [g], [(0, 0)])
    P = control.tf(P_NUM, P_DEN)
    Cr, Cy = _pid_tf(g, 0.5, 0.0), _pid_tf(g)
    T = control.feedback(P, Cy) * Cr  # Y = P (Cr R - Cy Y)
    t = np.linspace(0.0, 10.0, 1001)
    resp = cl.simulate(np.ones((1, t.size)), t=t)
    np.testing.assert_allclose(resp.y[0], control.step_response(T, t).outputs, atol=1e-9)
    U = control.feedback(1, Cy * P) * Cr
    np.testing.assert_allclose(resp.u[0], control.step_response(U, t).outputs, atol=1e-8)
    # the setpoint weights change neither the poles nor the load response
    cl1 = continuous_closed_loop(plant, [GAINS], [(0, 0)])
    np.testing.assert_allclose(_sorted(cl.poles()), _sorted(cl1.poles()), rtol=1e-12)


def test_continuous_algebraic_loop():
    # biproper plant (s+2)/(s+1) has D = 1; a P controller closes an algebraic loop: y = kp(r-y) + ...
    plant = Plant.from_tf([1.0, 2.0], [1.0, 1.0])
    g = PIDGains(kp=3.0, ki=2.0)
    cl = continuous_closed_loop(plant, [g], [(0, 0)])
    T = control.feedback(_pid_tf(g) * control.tf([1.0, 2.0], [1.0, 1.0]), 1)
    np.testing.assert_allclose(_sorted(cl.poles()), _sorted(control.poles(T)), rtol=1e-9)
    t = np.linspace(0.0, 5.0, 501)
    resp = cl.simulate(np.ones((1, t.size)), t=t)
    np.testing.assert_allclose(resp.y[0], control.step_response(T, t).outputs, atol=1e-10)
    assert resp.y[0, 0] == pytest.approx(3.0 / 4.0)  # y(0+) = kp D/(1 + kp D)


def test_ill_posed_loop_is_rejected():
    with pytest.raises(PlantError, match="ill-posed"):
        continuous_closed_loop(Plant.from_tf([1.0, 2.0], [1.0, 1.0]), [PIDGains(kp=-1.0)], [(0, 0)])


# --------------------------------------------------------------------------- SISO, discrete
@pytest.mark.parametrize("method", ["tustin", "backward", "zoh"])
def test_siso_discrete_against_feedback(method):
    dt = 0.05
    plant = Plant.from_tf(P_NUM, P_DEN)
    rec = discretize_pid(GAINS, dt, method)
    cl = discrete_closed_loop(plant.discretize(dt), [rec], [(0, 0)])
    Pz = control.c2d(control.tf(P_NUM, P_DEN), dt, "zoh")
    Cz = control.tf(list(rec.by), list(rec.a), dt)  # equal lengths: the same coefficients in z
    T = control.feedback(Cz * Pz, 1)
    np.testing.assert_allclose(_sorted(cl.poles()), _sorted(control.poles(T)), rtol=1e-8, atol=1e-12)
    N = 300
    resp = cl.simulate(np.ones((1, N)))
    np.testing.assert_allclose(resp.y[0], control.step_response(T, np.arange(N) * dt).outputs, atol=1e-9)
    np.testing.assert_allclose(resp.u[0], rec.simulate(np.ones(N), resp.y[0]), atol=1e-10)
    np.testing.assert_allclose(resp.t, np.arange(N) * dt)
    assert cl.is_stable() and cl.spectral_radius() == pytest.approx(max(abs(control.poles(T))), rel=1e-9)


def test_two_dof_discrete_against_interconnection():
    dt = 0.05
    g = GAINS.with_(b=0.5, c=0.0)
    rec = discretize_pid(g, dt, "tustin")
    cl = discrete_closed_loop(Plant.from_tf(P_NUM, P_DEN).discretize(dt), [rec], [(0, 0)])
    Pz = control.c2d(control.tf(P_NUM, P_DEN), dt, "zoh")
    Cr = control.tf(list(rec.br), list(rec.a), dt)
    Cy = control.tf(list(rec.by), list(rec.a), dt)
    T = control.feedback(Pz, Cy) * Cr
    N = 300
    resp = cl.simulate(np.ones((1, N)))
    np.testing.assert_allclose(resp.y[0], control.step_response(T, np.arange(N) * dt).outputs, atol=1e-9)


def test_discrete_algebraic_loop():
    # ZOH of a biproper plant keeps D = 1; the recurrence has b0 != 0
    dt = 0.1
    rec = discretize_pid(PIDGains(kp=2.0, ki=1.0), dt)
    cl = discrete_closed_loop(Plant.from_tf([1.0, 2.0], [1.0, 1.0]).discretize(dt), [rec], [(0, 0)])
    Pz = control.c2d(control.tf([1.0, 2.0], [1.0, 1.0]), dt, "zoh")
    T = control.feedback(control.tf(list(rec.by), list(rec.a), dt) * Pz, 1)
    np.testing.assert_allclose(_sorted(cl.poles()), _sorted(control.poles(T)), rtol=1e-9, atol=1e-12)
    resp = cl.simulate(np.ones((1, 50)))
    np.testing.assert_allclose(resp.y[0], control.step_response(T, np.arange(50) * dt).outputs, atol=1e-10)


def test_sampled_loop_with_dead_time():
    # 2 e^{-0.2 s}/(s+1) at dt = 0.05: four whole samples of delay -> z^-4 in python-control
    dt = 0.05
    g = PIDGains(kp=0.8, ki=1.0)
    cl = sampled_closed_loop(Plant.from_tf([2.0], [1.0, 1.0], delay=0.2), [g], [(0, 0)], dt)
    rec = discretize_pid(g, dt)
    Pz = control.c2d(control.tf([2.0], [1.0, 1.0]), dt, "zoh") * control.tf([1], [1, 0, 0, 0, 0], dt)
    T = control.feedback(control.tf(list(rec.by), list(rec.a), dt) * Pz, 1)
    N = 400
    resp = cl.simulate(np.ones((1, N)))
    np.testing.assert_allclose(resp.y[0], control.step_response(T, np.arange(N) * dt).outputs, atol=1e-9)
    assert cl.spectral_radius() == pytest.approx(max(abs(control.poles(T))), rel=1e-8)


def test_unstable_loop_detected():
    # the textbook chapter's example 5.3.2: Kp above Ku = 15 destabilises 1/(s(0.1s+1)(0.2s+1))
    plant = Plant.from_tf([1.0], [0.02, 0.3, 1.0, 0.0])
    assert continuous_closed_loop(plant, [PIDGains(kp=14.0)], [(0, 0)]).is_stable()
    unstable = continuous_closed_loop(plant, [PIDGains(kp=16.0)], [(0, 0)])
    assert not unstable.is_stable() and unstable.spectral_abscissa() > 0


# --------------------------------------------------------------------------- MIMO
def _two_by_two(G11, G12, G21, G22):
    """One state-space model of [[G11, G12], [G21, G22]] (SISO blocks, no slycot needed)."""
    blocks = control.append(*(control.ss(g) for g in (G11, G12, G21, G22)))
    B = blocks.B @ np.array([[1, 0], [0, 1], [1, 0], [0, 1]])
    C = np.array([[1, 1, 0, 0], [0, 0, 1, 1]]) @ blocks.C
    D = np.array([[1, 1, 0, 0], [0, 0, 1, 1]]) @ blocks.D @ np.array([[1, 0], [0, 1], [1, 0], [0, 1]])
    return control.ss(blocks.A, B, C, D)


G11 = control.tf([1.0], [1.0, 1.0])
G12 = control.tf([0.4], [1.0, 2.0])
G21 = control.tf([0.3], [1.0, 3.0])
G22 = control.tf([2.0], [1.0, 1.0, 1.0])
C1 = PIDGains(kp=1.5, ki=1.0)
C2 = PIDGains(kp=0.8, ki=0.6, kd=0.2, tf=0.02)


def test_diagonal_plant_is_two_independent_loops():
    zero = control.tf([0.0], [1.0])
    plant = Plant.from_control(_two_by_two(G11, zero, zero, G22))
    cl = continuous_closed_loop(plant, [C1, C2], [(0, 0), (1, 1)])
    T1 = control.feedback(_pid_tf(C1) * G11, 1)
    T2 = control.feedback(_pid_tf(C2) * G22, 1)
    assert plant.nstates == 3  # the zero blocks have no states
    expected = np.concatenate([control.poles(T1), control.poles(T2)])
    np.testing.assert_allclose(_sorted(cl.poles()), _sorted(expected), rtol=1e-8)
    w = np.logspace(-2, 2, 40)
    L = loop_at_a_time(
        plant.frequency_response(w), np.array([C1.frequency_response(w), C2.frequency_response(w)]), [(0, 0), (1, 1)]
    )
    np.testing.assert_allclose(L[0], C1.frequency_response(w) * G11(1j * w), rtol=1e-10)
    np.testing.assert_allclose(L[1], C2.frequency_response(w) * G22(1j * w), rtol=1e-10)


def test_coupled_loop_gain_with_other_loop_closed():
    plant = Plant.from_control(_two_by_two(G11, G12, G21, G22))
    w = np.logspace(-2, 2, 60)
    s = 1j * w
    c1, c2 = C1.frequency_response(w), C2.frequency_response(w)
    g11, g12, g21, g22 = G11(s), G12(s), G21(s), G22(s)
    L = loop_at_a_time(plant.frequency_response(w), np.array([c1, c2]), [(0, 0), (1, 1)])
    np.testing.assert_allclose(L[0], c1 * (g11 - g12 * c2 * g21 / (1 + c2 * g22)), rtol=1e-9)
    np.testing.assert_allclose(L[1], c2 * (g22 - g21 * c1 * g12 / (1 + c1 * g11)), rtol=1e-9)


def test_off_diagonal_pairing_loop_gain():
    # loop 0: y1 <- u0 with c1, loop 1: y0 <- u1 with c2; breaking loop 0 at u0:
    # L_0 = c1 (G10 - G11 c2 G00 / (1 + c2 G01))
    plant = Plant.from_control(_two_by_two(G11, G12, G21, G22))
    w = np.logspace(-2, 2, 30)
    s = 1j * w
    c1, c2 = C1.frequency_response(w), C2.frequency_response(w)
    g00, g01, g10, g11 = G11(s), G12(s), G21(s), G22(s)
    L = loop_at_a_time(plant.frequency_response(w), np.array([c1, c2]), [(1, 0), (0, 1)])
    np.testing.assert_allclose(L[0], c1 * (g10 - g11 * c2 * g00 / (1 + c2 * g01)), rtol=1e-9)


def test_coupled_closed_loop_against_python_control():
    Gss = _two_by_two(G11, G12, G21, G22)
    plant = Plant.from_control(Gss)
    cl = continuous_closed_loop(plant, [C1, C2], [(0, 0), (1, 1)])
    K = control.append(control.ss(_pid_tf(C1)), control.ss(_pid_tf(C2)))
    T = control.feedback(Gss * K, np.eye(2))
    np.testing.assert_allclose(_sorted(cl.poles()), _sorted(control.poles(T)), rtol=1e-7)
    t = np.linspace(0.0, 8.0, 801)
    r = np.vstack([np.ones(t.size), np.zeros(t.size)])
    resp = cl.simulate(r, t=t)
    ref = control.forced_response(T, t, r).outputs
    np.testing.assert_allclose(resp.y, ref, atol=1e-8)
    # actuator commands: u = K (r - y)
    Kr = control.feedback(K, Gss)
    np.testing.assert_allclose(resp.u, control.forced_response(Kr, t, r).outputs, atol=1e-7)
    assert cl.noutputs == 2 and cl.ninputs == 2 and cl.nloops == 2


def test_swapped_pairing_against_python_control():
    Gss = _two_by_two(G11, G12, G21, G22)
    plant = Plant.from_control(Gss)
    g0, g1 = PIDGains(kp=0.5, ki=0.3), PIDGains(kp=0.4, ki=0.2)
    cl = continuous_closed_loop(plant, [g0, g1], [(1, 0), (0, 1)])
    # u0 = c0 (r0 - y1), u1 = c1 (r1 - y0): K acts on the permuted error
    perm = control.ss([], [], [], [[0.0, 1.0], [1.0, 0.0]])
    K = control.append(control.ss(_pid_tf(g0)), control.ss(_pid_tf(g1))) * perm
    loop = control.feedback(Gss * K, np.eye(2))  # reference in output space
    np.testing.assert_allclose(_sorted(cl.poles()), _sorted(control.poles(loop)), rtol=1e-7)


def test_discrete_mimo_against_python_control():
    dt = 0.05
    Gss = _two_by_two(G11, G12, G21, G22)
    plant = Plant.from_control(Gss)
    recs = [discretize_pid(C1, dt), discretize_pid(C2, dt)]
    cl = discrete_closed_loop(plant.discretize(dt), recs, [(0, 0), (1, 1)])
    Gz = control.c2d(Gss, dt, "zoh")
    K = control.append(*(control.ss(control.tf(list(r.by), list(r.a), dt)) for r in recs))
    T = control.feedback(Gz * K, np.eye(2))
    np.testing.assert_allclose(_sorted(cl.poles()), _sorted(control.poles(T)), rtol=1e-7, atol=1e-10)
    N = 200
    r = np.vstack([np.zeros(N), np.ones(N)])
    resp = cl.simulate(r)
    np.testing.assert_allclose(resp.y, control.forced_response(T, np.arange(N) * dt, r).outputs, atol=1e-8)
    np.testing.assert_allclose(np.diag(cl.dc_gain()), [1.0, 1.0], atol=1e-9)


def test_unpaired_input_is_held_at_zero():
    plant = Plant.from_control(_two_by_two(G11, G12, G21, G22))
    cl = continuous_closed_loop(plant, [C1], [(0, 0)])
    t = np.linspace(0, 5, 501)
    resp = cl.simulate(np.ones((1, t.size)), t=t)
    np.testing.assert_allclose(resp.u[1], 0.0, atol=1e-14)
    T = control.feedback(_pid_tf(C1) * G11, 1)
    np.testing.assert_allclose(resp.y[0], control.step_response(T, t).outputs, atol=1e-9)
    # y1 sees u0 through G21
    np.testing.assert_allclose(
        resp.y[1], control.step_response(G21 * control.feedback(_pid_tf(C1), G11), t).outputs, atol=1e-9
    )


def test_sensitivities():
    plant = Plant.from_control(_two_by_two(G11, G12, G21, G22))
    w = np.logspace(-2, 2, 25)
    G = plant.frequency_response(w)
    Cf = np.array([C1.frequency_response(w), C2.frequency_response(w)])
    pairs = [(0, 0), (1, 1)]
    Si = input_sensitivity(G, Cf, pairs)
    So = output_sensitivity(G, Cf, pairs)
    L = loop_at_a_time(G, Cf, pairs)
    for k in range(w.size):
        K = np.diag(Cf[:, k])
        np.testing.assert_allclose(Si.matrix[:, :, k], np.linalg.inv(np.eye(2) + K @ G[:, :, k]), rtol=1e-10)
        np.testing.assert_allclose(So.matrix[:, :, k], np.linalg.inv(np.eye(2) + G[:, :, k] @ K), rtol=1e-10)
        assert Si.sigma_max[k] == pytest.approx(np.linalg.norm(Si.matrix[:, :, k], 2), rel=1e-12)
    np.testing.assert_allclose(Si.matrix[0, 0], 1 / (1 + L[0]), rtol=1e-10)
    assert So.peak == pytest.approx(So.sigma_max.max())


def test_margins_with_other_loops_closed():
    zero = control.tf([0.0], [1.0])
    diag = Plant.from_control(_two_by_two(G11, zero, zero, G22))
    multi = stability_margins(loop_response_with_others_closed(diag, [C1, C2], [(0, 0), (1, 1)], 1))
    single = stability_margins(loop_response(Plant.from_tf([2.0], [1.0, 1.0, 1.0]), C2))
    assert multi.pm == pytest.approx(single.pm, rel=1e-7)
    assert multi.ms == pytest.approx(single.ms, rel=1e-7)
    sampled = stability_margins(loop_response_with_others_closed(diag, [C1, C2], [(0, 0), (1, 1)], 1, dt=0.01))
    single_sampled = stability_margins(loop_response(Plant.from_tf([2.0], [1.0, 1.0, 1.0]), C2, dt=0.01))
    assert sampled.pm == pytest.approx(single_sampled.pm, rel=1e-7)
    assert sampled.gm == pytest.approx(single_sampled.gm, rel=1e-7)


# --------------------------------------------------------------------------- errors
def test_delay_and_ideal_derivative_rejected():
    with pytest.raises(PlantError, match=r"pade\(order\).*discretize\(dt\)"):
        continuous_closed_loop(Plant.from_tf([1.0], [1.0, 1.0], delay=0.1), [C1], [(0, 0)])
    with pytest.raises(NotApplicableError, match="tf > 0"):
        continuous_closed_loop(Plant.from_tf([1.0], [1.0, 1.0]), [PIDGains(kp=1.0, kd=0.1)], [(0, 0)])


@pytest.mark.parametrize(
    ("pairing", "count", "error", "match"),
    [
        ([(0, 0)], 2, ValueError, "one \\(output, input\\) pair per controller"),
        ([(0, 2)], 1, PlantError, "does not exist"),
        ([(0, 0), (1, 0)], 2, PlantError, "same plant input"),
    ],
)
def test_bad_pairing(pairing, count, error, match):
    plant = Plant.from_control(_two_by_two(G11, G12, G21, G22))
    with pytest.raises(error, match=match):
        continuous_closed_loop(plant, [C1] * count, pairing)


def test_bad_simulation_input_and_sample_time():
    dt = 0.1
    dp = Plant.from_tf(P_NUM, P_DEN).discretize(dt)
    with pytest.raises(PlantError, match="same sample time"):
        discrete_closed_loop(dp, [discretize_pid(C1, 0.2)], [(0, 0)])
    cl = discrete_closed_loop(dp, [discretize_pid(C1, dt)], [(0, 0)])
    with pytest.raises(ValueError, match="r must have shape"):
        cl.simulate(np.ones((2, 10)))
    with pytest.raises(ValueError, match="d must have shape"):
        cl.simulate(np.ones((1, 10)), np.ones((1, 5)))
    cc = continuous_closed_loop(Plant.from_tf(P_NUM, P_DEN), [C1], [(0, 0)])
    with pytest.raises(ValueError, match="needs the time grid"):
        cc.simulate(np.ones((1, 10)))
    with pytest.raises(ValueError, match="uniform"):
        cc.simulate(np.ones((1, 3)), t=[0.0, 0.1, 0.3])
    assert isinstance(cl.simulate(np.ones(10)), ClosedLoopResponse)  # 1-D r for a single loop


def test_discrete_closed_loop_needs_discrete_plant():
    with pytest.raises(PlantError, match="DiscretePlant"):
        discrete_closed_loop(Plant.from_tf(P_NUM, P_DEN), [discretize_pid(C1, 0.1)], [(0, 0)])
    assert isinstance(Plant.from_tf(P_NUM, P_DEN).discretize(0.1), DiscretePlant)
    assert math.isfinite(continuous_closed_loop(Plant.from_tf(P_NUM, P_DEN), [C1], [(0, 0)]).spectral_radius())
