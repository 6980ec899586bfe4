"""``result.controller(name)`` and ``LoopController.to_control()`` against python-control.

Reference values come from python-control itself (``feedback``, ``c2d``, ``step_response``
on the plant ``G(s) = 2/(s + 1)``) and from the PID formulas written out here: the continuous
``C(s) = kp + ki/s + kd s/(tf s + 1)`` and, for a sampled design, the textbook discretizations
(Tustin ``s = (2/T)(z - 1)/(z + 1)``, backward Euler ``s = (z - 1)/(T z)``). The designs are given
gains, verified by pidsynth's independent verifier (no optimization), so the numbers pinned below
do not depend on a solver.
"""

from __future__ import annotations

import dataclasses

import control
import numpy as np
import pytest

from pidsynth import LoopConfig, Objective, PIDGains, Plant, Problem, Scenario, SynthesisResult
from pidsynth.controller.transfer import LoopController, pid_polynomials
from pidsynth.errors import NotApplicableError
from pidsynth.synthesis.result import SolverReport, SynthesisStatus
from pidsynth.verification.robust import verify_gains

HORIZON = 6.0


def designed(gains: PIDGains, *, dt: float | None, method: str = "tustin", structure: str = "pi") -> SynthesisResult:
    """A result for given gains on G = 2/(s+1): one loop "x", one unit reference step, verified."""
    loop = LoopConfig("x", 0, 0, structure=structure, b=gains.b, c=gains.c)
    problem = Problem(
        plant=Plant.from_tf([2.0], [1.0, 1.0]),
        loops=(loop,),
        scenarios=(Scenario("step", "reference_step", 1.0, loop=0),),
        requirements=(),
        objective=Objective(),
        horizon=HORIZON,
        dt=dt,
        method=method,
    )
    verdict, evaluation = verify_gains(problem, [gains])
    solver = SolverReport("given", 0, 0.0, 0.0, "given", (), ())
    return SynthesisResult(
        problem, SynthesisStatus.from_verdict(verdict), (gains,), verdict, solver, (), (), evaluation
    )


def plant_tf():
    return control.tf([2.0], [1.0, 1.0])


def step_of(system, t: np.ndarray) -> np.ndarray:
    return np.asarray(control.step_response(system, T=t).outputs).ravel()


# ------------------------------------------------------------------------------ the object
def test_controller_is_a_frozen_record_of_the_loop():
    gains = PIDGains(kp=1.0, ki=2.0)
    c = designed(gains, dt=0.05).controller("x")
    assert isinstance(c, LoopController)
    assert (c.name, c.gains, c.structure.value, c.sample_time, c.method.value) == ("x", gains, "pi", 0.05, "tustin")
    assert c.sampled
    with pytest.raises(dataclasses.FrozenInstanceError):
        c.name = "y"  # type: ignore[misc]


def test_continuous_design_has_no_sample_time_or_method():
    c = designed(PIDGains(kp=1.0, ki=2.0), dt=None).controller("x")
    assert c.sample_time is None and c.method is None and not c.sampled
    with pytest.raises(ValueError, match="continuous design"):
        c.recurrence()
    assert c.recurrence(0.01).dt == 0.01


def test_unknown_loop_name_suggests_the_nearest():
    result = designed(PIDGains(kp=1.0, ki=2.0), dt=0.05)
    with pytest.raises(NotApplicableError, match=r"no loop named 'xx'.*did you mean 'x'\?"):
        result.controller("xx")
    with pytest.raises(ValueError, match="the loops are x"):
        result.controller("theta")


def test_path_must_be_y_or_r():
    c = designed(PIDGains(kp=1.0, ki=2.0), dt=0.05).controller("x")
    with pytest.raises(ValueError, match="path must be 'y'"):
        c.to_control("e")  # type: ignore[arg-type]


# ------------------------------------------------------------------------------ continuous designs
W = np.array([0.05, 0.3, 1.0, 4.0, 20.0, 150.0])


@pytest.mark.parametrize(
    "gains",
    [
        PIDGains(kp=1.0, ki=2.0),
        PIDGains(kp=1.5, ki=2.0, kd=0.2, tf=0.02),
        PIDGains(kp=0.8),
        PIDGains(kp=1.2, kd=0.1, tf=0.01),
    ],
)
def test_continuous_transfer_function_is_the_pid_formula(gains):
    s = 1j * W
    expected = gains.kp + gains.ki / s + gains.kd * s / (gains.tf * s + 1)
    C = LoopController("x", gains, gains.structure).to_control()
    assert C.dt == 0 or C.dt is None
    np.testing.assert_allclose(C(s), expected, rtol=1e-12)


def test_continuous_polynomials_of_a_filtered_pid():
    # kp + ki/s + kd s/(tf s + 1) over s (tf s + 1): (kp tf + kd) s^2 + (kp + ki tf) s + ki
    num, den = pid_polynomials(PIDGains(kp=1.0, ki=2.0, kd=0.5, tf=0.05))
    np.testing.assert_allclose(num, [0.55, 1.1, 2.0], rtol=1e-14)
    np.testing.assert_allclose(den, [0.05, 1.0, 0.0], rtol=1e-14)


def test_reference_path_has_the_setpoint_weights():
    gains = PIDGains(kp=1.5, ki=2.0, kd=0.2, tf=0.02, b=0.4, c=0.0)
    c = LoopController("x", gains, "pid")
    s = 1j * W
    np.testing.assert_allclose(c.to_control("r")(s), 0.4 * 1.5 + 2.0 / s, rtol=1e-12)
    np.testing.assert_allclose(c.to_control("y")(s), 1.5 + 2.0 / s + 0.2 * s / (0.02 * s + 1), rtol=1e-12)


def test_continuous_closed_loop_step_matches_the_verified_response():
    result = designed(PIDGains(kp=1.0, ki=2.0), dt=None)
    response = result.evaluation.responses["step"]
    C = result.controller("x").to_control()
    expected = step_of(control.feedback(C * plant_tf()), response.t)
    # the verifier runs the continuous controller as a Tustin recurrence at horizon/2000/8 s, the
    # plant sampled exactly in between: within 1e-3 of the continuous loop for this step
    np.testing.assert_allclose(response.y[0], expected, atol=1e-3)
    assert expected[-1] == pytest.approx(1.0, abs=1e-3)  # integral action: no steady-state error


def test_continuous_two_degree_of_freedom_step_uses_both_paths():
    gains = PIDGains(kp=1.5, ki=2.0, kd=0.2, tf=0.02, b=0.4, c=0.0)
    result = designed(gains, dt=None, structure="pid")
    response = result.evaluation.responses["step"]
    c = result.controller("x")
    # y = G / (1 + G C_y) * C_r r
    expected = step_of(control.feedback(plant_tf(), c.to_control("y")) * c.to_control("r"), response.t)
    np.testing.assert_allclose(response.y[0], expected, atol=1e-3)
    # with b = 0.4 the initial kick is 40 % of the 1-DOF loop's: u(0+) = b kp = 0.6
    assert response.u[0, 0] == pytest.approx(0.6, rel=0.05)


# ------------------------------------------------------------------------------ sampled designs
T = 0.05
W_SAMPLED = np.array([0.1, 1.0, 5.0, 20.0, 50.0])  # below the Nyquist frequency pi/T = 62.8 rad/s


def tustin_pi(kp: float, ki: float, z: np.ndarray) -> np.ndarray:
    return kp + ki * (T / 2) * (z + 1) / (z - 1)


def test_sampled_transfer_function_is_the_recurrence():
    result = designed(PIDGains(kp=1.0, ki=2.0), dt=T)
    c = result.controller("x")
    C = c.to_control()
    assert C.dt == T
    z = np.exp(1j * W_SAMPLED * T)
    np.testing.assert_allclose(C(z), result.recurrences()[0].frequency_response(W_SAMPLED), rtol=1e-12)
    np.testing.assert_allclose(C(z), tustin_pi(1.0, 2.0, z), rtol=1e-12)


def test_sampled_backward_euler_pid_is_the_textbook_map():
    gains = PIDGains(kp=1.2, ki=2.0, kd=0.1, tf=0.04)
    C = designed(gains, dt=T, method="backward", structure="pid").controller("x").to_control()
    z = np.exp(1j * W_SAMPLED * T)
    s = (z - 1) / (T * z)
    np.testing.assert_allclose(C(z), 1.2 + 2.0 / s + 0.1 * s / (0.04 * s + 1), rtol=1e-12)


@pytest.mark.parametrize(
    ("gains", "method", "structure"),
    [
        (PIDGains(kp=1.0, ki=2.0), "tustin", "pi"),
        (PIDGains(kp=1.2, ki=2.0, kd=0.1, tf=0.04), "backward", "pid"),
        (PIDGains(kp=1.2, ki=2.0, kd=0.1, tf=0.04), "zoh", "pid"),
    ],
)
def test_sampled_closed_loop_step_matches_the_verifier_at_the_samples(gains, method, structure):
    result = designed(gains, dt=T, method=method, structure=structure)
    response = result.evaluation.responses["step"]
    oversample = result.problem.verification.oversample
    t_samples = response.t[::oversample]
    assert t_samples[1] == pytest.approx(T)
    C = result.controller("x").to_control()
    loop = control.feedback(C * control.c2d(plant_tf(), T, "zoh"))
    expected = step_of(loop, t_samples)
    # both are the exact ZOH loop: only round-off apart
    np.testing.assert_allclose(response.y[0, ::oversample], expected, atol=1e-9)


def test_sampled_two_degree_of_freedom_step_matches_the_verifier():
    gains = PIDGains(kp=1.0, ki=2.0, b=0.3)
    result = designed(gains, dt=T)
    response = result.evaluation.responses["step"]
    oversample = result.problem.verification.oversample
    c = result.controller("x")
    Cr, Cy = c.to_control("r"), c.to_control("y")
    z = np.exp(1j * W_SAMPLED * T)
    np.testing.assert_allclose(Cr(z), 0.3 * 1.0 + 2.0 * (T / 2) * (z + 1) / (z - 1), rtol=1e-12)
    loop = control.feedback(control.c2d(plant_tf(), T, "zoh"), Cy) * Cr
    expected = step_of(loop, response.t[::oversample])
    np.testing.assert_allclose(response.y[0, ::oversample], expected, atol=1e-9)
