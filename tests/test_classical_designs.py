"""Frequency-domain Ziegler–Nichols and root-locus designs (pidsynth.synthesis.classical.designs).

References (the corrected worked examples of the textbook chapter, and closed forms):

* 5.3.3: ``4/((0.1s+1)(0.2s+1)(0.5s+1))``, PID: Ti = 0.7, Td = 0.1429 and the
  compensated loop is ``K/(s(0.1s+1))``. Its phase is ``-90° - atan(0.1 w)``,
  so PM = 45° needs ``w = 10``, ``K = 10*sqrt(2)`` and PM = 50° needs
  ``w = 10*tan(40°)``, ``K = w*sqrt(1 + (0.1w)**2)``: Kp = K*0.7/4 in
  1.92..2.47. The printed K = 3.8019 gives PM ≈ 70.3°. Margins are checked
  with ``control.margin``.
* 5.4.1: ``5/(s(s+1))``, P, zeta = 0.707: ``s_d = -0.5 + 0.5j``, K = 0.5, Kp = 0.1,
  overshoot ≈ 4.3 %, 2 % settling ≈ 8.5 s (``control.step_info``).
* 5.4.2: ``5/(s+1)``, PI, 5 % overshoot, 1 s settling in the 5 % band:
  zeta = 0.6901, wn = 4.3472, s_d = -3 + 3.146j. The closed loop
  ``s**2 + (1 + K)s + K z`` with K = 5 Kp must equal ``(s + 3)**2 + 3.146**2``,
  so K = 5 and z = wn**2/5 — the angle/magnitude conditions give exactly this.
  With the chapter's rounded ``s_d = -3 + 3j`` the zero is at -3.6 as printed and
  K = 5 (the printed K = 4.73 was read off the locus plot; it puts the poles at
  -2.865 ± 2.97j, not at s_d). The simulated overshoot is ≈ 15 %, not 5 %.
"""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

from pidsynth.controller.gains import PIDGains, Structure
from pidsynth.errors import NotApplicableError
from pidsynth.plant.lti import Plant
from pidsynth.synthesis.classical.designs import (
    damping_from_overshoot,
    design_p_damping,
    design_pi_root_locus,
    design_zn_frequency,
)

DEN_533 = np.polymul(np.polymul([0.1, 1.0], [0.2, 1.0]), [0.5, 1.0])
PLANT_533 = Plant.from_tf([4.0], DEN_533)
G_533 = control.tf([4.0], DEN_533)


def ideal_controller(gains: PIDGains) -> control.TransferFunction:
    """Kp (1 + 1/(Ti s) + Td s) as a transfer function (no derivative filter)."""
    s = control.tf("s")
    c = gains.kp + 0 * s
    if gains.ki:
        c = c + gains.ki / s
    if gains.kd:
        c = c + gains.kd * s
    return c


def margins(loop: control.TransferFunction) -> tuple[float, float]:
    gm, pm, _wpc, _wgc = control.margin(loop)
    return gm, pm


@pytest.mark.parametrize(
    ("pm", "omega"),
    [(45.0, 10.0), (50.0, 10.0 * math.tan(math.radians(40.0)))],
)
def test_seed_533_pid_reaches_the_ends_of_the_margin_range(pm: float, omega: float) -> None:
    design = design_zn_frequency(PLANT_533, "pid", phase_margin=pm)
    loop_gain = omega * math.hypot(1.0, 0.1 * omega)
    assert design.gains.ti == pytest.approx(0.7, rel=1e-12)
    assert design.gains.td == pytest.approx(0.1 / 0.7, rel=1e-12)
    assert design.loop_gain == pytest.approx(loop_gain, rel=1e-9)
    assert design.gains.kp == pytest.approx(loop_gain * 0.7 / 4.0, rel=1e-9)
    assert 1.91 < design.gains.kp < 2.48
    gm, measured_pm = margins(ideal_controller(design.gains) * G_533)
    assert measured_pm == pytest.approx(pm, abs=1e-3)
    assert design.phase_margin == pytest.approx(pm, abs=1e-9)
    assert math.isinf(design.gain_margin) and math.isinf(gm)
    assert design.time_constants == pytest.approx((0.5, 0.2, 0.1))


def test_seed_533_printed_gain_corresponds_to_70_degrees() -> None:
    design = design_zn_frequency(PLANT_533, "pid", phase_margin=70.3)
    assert design.loop_gain == pytest.approx(3.8019, rel=2e-3)
    assert design.gains.kp == pytest.approx(0.6653, rel=2e-3)


# After the PID cancels two lags the loop never reaches -180°: no gain margin to set (see the error table).
MARGIN_CASES = [
    (structure, pm, gm)
    for structure in ("p", "pi", "pid")
    for pm, gm in ((45.0, None), (60.0, None), (45.0, 8.0), (None, 10.0))
    if not (structure == "pid" and pm is None)
]


@pytest.mark.parametrize(("structure", "pm", "gm"), MARGIN_CASES)
def test_margins_agree_with_python_control(structure: str, pm: float | None, gm: float | None) -> None:
    design = design_zn_frequency(PLANT_533, structure, phase_margin=pm, gain_margin=gm)
    gm_abs, measured_pm = margins(ideal_controller(design.gains) * G_533)
    gm_db = 20 * math.log10(gm_abs) if math.isfinite(gm_abs) else math.inf
    assert design.phase_margin == pytest.approx(measured_pm, abs=1e-3)
    both_infinite = math.isinf(design.gain_margin) and math.isinf(gm_db)
    assert both_infinite or design.gain_margin == pytest.approx(gm_db, abs=1e-3)
    if design.binding == "phase_margin":
        assert measured_pm == pytest.approx(pm, abs=1e-3)
        assert gm is None or gm_db >= gm - 1e-6
    else:
        assert gm_db == pytest.approx(gm, abs=1e-3)
        assert pm is None or measured_pm >= pm - 1e-6


def test_structure_zeros_cancel_the_slowest_lags() -> None:
    pi = design_zn_frequency(PLANT_533, "pi")
    assert pi.gains.ti == pytest.approx(0.5) and pi.gains.kd == 0.0
    pid = design_zn_frequency(PLANT_533, "pid")
    # Ti Td s^2 + Ti s + 1 = (0.5 s + 1)(0.2 s + 1)
    assert np.polymul([0.5, 1.0], [0.2, 1.0]) == pytest.approx([pid.gains.ti * pid.gains.td, pid.gains.ti, 1.0])


def test_dead_time_is_kept_exact() -> None:
    # 2 exp(-0.2 s)/(s+1) with PI Ti = 1: loop K exp(-0.2 s)/s, phase -90° - 0.2 w.
    design = design_zn_frequency(Plant.from_tf([2.0], [1.0, 1.0], 0.2), "pi", phase_margin=60.0)
    omega = math.radians(30.0) / 0.2
    assert design.loop_gain == pytest.approx(omega, rel=1e-9)
    assert design.gains.kp == pytest.approx(omega * 1.0 / 2.0, rel=1e-9)
    assert design.phase_crossover_frequency == pytest.approx(math.radians(90.0) / 0.2, rel=1e-9)
    assert design.gain_margin == pytest.approx(-20 * math.log10(omega / (math.pi / 2 / 0.2)), rel=1e-9)


def test_low_gain_margin_is_reported() -> None:
    # P on the three lags at PM 30°: the gain margin drops below the 8 dB the method asks for.
    design = design_zn_frequency(PLANT_533, "p", phase_margin=30.0)
    assert design.gain_margin < 8.0
    assert any("below the 8 dB" in w for w in design.warnings)


@pytest.mark.parametrize(
    ("plant", "structure", "kwargs", "match"),
    [
        (Plant.from_tf([1.0, 1.0], [1.0, 5.0, 6.0]), "pid", {}, "zeros"),
        (Plant.from_tf([1.0], [0.3, 0.5, 100.0]), "pi", {}, "complex"),
        (Plant.from_tf([1.0], [1.0, 1.0, 0.0]), "pi", {}, "right of the origin"),
        (PLANT_533, "pd", {}, "not PD"),
        (Plant.from_tf([1.0], [1.0, 1.0]), "pid", {}, "only one"),
        (Plant.from_tf([1.0], [1.0, 1.0]), "p", {}, "never reaches"),
        (PLANT_533, "pid", {"phase_margin": None, "gain_margin": 8.0}, "gain margin is infinite"),
        (PLANT_533, "pid", {"phase_margin": None}, "phase_margin"),
        (PLANT_533, "pid", {"phase_margin": 200.0}, "below 180"),
        (PLANT_533, "pidd", {}, "unknown controller structure"),
    ],
)
def test_frequency_design_not_applicable(plant: Plant, structure: str, kwargs: dict, match: str) -> None:
    with pytest.raises(NotApplicableError, match=match):
        design_zn_frequency(plant, structure, **kwargs)


# ---------------------------------------------------------------------- root locus
MOTOR = Plant.from_tf([5.0], [1.0, 1.0, 0.0])
SPEED = Plant.from_tf([5.0], [1.0, 1.0])


def test_seed_541_p_for_damping() -> None:
    design = design_p_damping(MOTOR, 0.707)
    assert design.structure is Structure.P
    assert design.dominant_pole.real == pytest.approx(-0.5, rel=1e-9)
    assert design.dominant_pole.imag == pytest.approx(0.5, rel=1e-3)
    assert design.locus_gain == pytest.approx(0.5, rel=1e-3)
    assert design.gains.kp == pytest.approx(0.1, rel=1e-3)
    closed = control.feedback(design.gains.kp * control.tf([5.0], [1.0, 1.0, 0.0]))
    poles = control.poles(closed)
    assert np.min(np.abs(poles - design.dominant_pole)) < 1e-9
    info = control.step_info(closed, T=np.linspace(0.0, 30.0, 30001))
    assert info["Overshoot"] == pytest.approx(4.3, abs=0.05)
    assert info["SettlingTime"] == pytest.approx(8.5, abs=0.1)
    assert design.overshoot == pytest.approx(info["Overshoot"], abs=1e-3)
    assert design.settling_time == pytest.approx(info["SettlingTime"], abs=0.01)
    assert design.predicted_settling_time == pytest.approx(8.0, rel=1e-3)  # 4/(zeta wn), seed Remark 5.4.1


def test_p_damping_exact_on_a_third_order_plant() -> None:
    # 1/(s(s+1)(s+2)) with zeta = 0.5; python-control gives the closed-loop poles.
    plant = Plant.from_tf([1.0], [1.0, 3.0, 2.0, 0.0])
    design = design_p_damping(plant, 0.5)
    poles = control.poles(control.feedback(design.gains.kp * control.tf([1.0], [1.0, 3.0, 2.0, 0.0])))
    pair = poles[np.argmin(np.abs(poles - design.dominant_pole))]
    assert abs(pair - design.dominant_pole) < 1e-8
    assert -pair.real / abs(pair) == pytest.approx(0.5, rel=1e-9)
    assert design.gains.kp > 0


def test_channel_of_a_mimo_plant_designs_like_the_siso_plant() -> None:
    # Two decoupled channels in one state space: channel 0 carries channel 1's states as
    # uncontrollable/unobservable modes, which the designs must ignore.
    first = control.ss(control.tf([5.0], [1.0, 1.0, 0.0]))
    second = control.ss(control.tf([4.0], DEN_533))
    both = control.append(first, second)
    plant = Plant(both.A, both.B, both.C, both.D)
    p_design = design_p_damping(plant.subsystem(0, 0), 0.707)
    assert p_design.gains.kp == pytest.approx(design_p_damping(MOTOR, 0.707).gains.kp, rel=1e-6)
    assert p_design.warnings == ()
    assert len(p_design.closed_loop_poles) == 2
    f_design = design_zn_frequency(plant.subsystem(1, 1), "pid", phase_margin=45.0)
    assert f_design.gains.kp == pytest.approx(10 * math.sqrt(2) * 0.7 / 4, rel=1e-6)


def test_seed_542_pi_with_the_exact_dominant_pole() -> None:
    design = design_pi_root_locus(SPEED, 5.0, 1.0, 5.0)
    zeta = design.zeta
    assert zeta == pytest.approx(0.6901, abs=5e-5)
    assert design.natural_frequency == pytest.approx(4.3472, abs=5e-5)
    assert design.dominant_pole.real == pytest.approx(-3.0, rel=1e-12)
    omega_d = 3.0 / zeta * math.sqrt(1 - zeta**2)
    assert design.dominant_pole.imag == pytest.approx(omega_d, rel=1e-12)
    # s^2 + (1 + K) s + K z = (s + 3)^2 + omega_d^2
    assert design.locus_gain == pytest.approx(5.0, rel=1e-9)
    assert design.controller_zero == pytest.approx(-(9.0 + omega_d**2) / 5.0, rel=1e-9)
    assert design.gains.kp == pytest.approx(1.0, rel=1e-9)
    assert design.gains.ki == pytest.approx((9.0 + omega_d**2) / 5.0, rel=1e-9)
    closed = control.feedback(
        control.tf([design.gains.kp, design.gains.ki], [1.0, 0.0]) * control.tf([5.0], [1.0, 1.0])
    )
    assert np.min(np.abs(control.poles(closed) - design.dominant_pole)) < 1e-9
    info = control.step_info(closed, T=np.linspace(0.0, 5.0, 10001), SettlingTimeThreshold=0.05)
    assert design.overshoot == pytest.approx(info["Overshoot"], abs=1e-3)
    assert design.overshoot > 10.0  # far above the 5 % asked
    assert any("approximate" in w and "overshoot" in w for w in design.warnings)


def test_seed_542_pi_with_the_rounded_dominant_pole() -> None:
    design = design_pi_root_locus(SPEED, 5.0, 1.0, 5.0, dominant_pole=-3 + 3j)
    assert design.controller_zero == pytest.approx(-3.6, rel=1e-12)
    assert design.locus_gain == pytest.approx(5.0, rel=1e-12)
    assert design.gains.kp == pytest.approx(1.0, rel=1e-12)
    assert design.gains.ki == pytest.approx(3.6, rel=1e-12)
    closed = control.feedback(control.tf([1.0, 3.6], [1.0, 0.0]) * control.tf([5.0], [1.0, 1.0]))
    info = control.step_info(closed, T=np.linspace(0.0, 5.0, 10001), SettlingTimeThreshold=0.05)
    assert design.overshoot == pytest.approx(info["Overshoot"], abs=1e-3)
    assert design.overshoot == pytest.approx(14.5, abs=0.1)
    assert design.warnings


def test_pi_root_locus_on_a_second_order_plant_places_the_poles() -> None:
    num, den = [2.0], np.polymul([1.0, 1.0], [1.0, 2.0])
    design = design_pi_root_locus(Plant.from_tf(num, den), 10.0, 3.0, 2.0)
    assert design.zeta == pytest.approx(damping_from_overshoot(10.0))
    assert -design.dominant_pole.real == pytest.approx(4.0 / 3.0, rel=1e-12)
    controller = control.tf([design.gains.kp, design.gains.ki], [1.0, 0.0])
    poles = control.poles(control.feedback(controller * control.tf(num, den)))
    assert np.min(np.abs(poles - design.dominant_pole)) < 1e-8
    assert len(design.closed_loop_poles) == 3


def test_damping_from_overshoot_matches_the_second_order_formula() -> None:
    for overshoot in (1.0, 4.3213918, 20.0, 50.0):
        zeta = damping_from_overshoot(overshoot)
        assert 100 * math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2)) == pytest.approx(overshoot, rel=1e-12)


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: design_p_damping(MOTOR, 1.2), "zeta must be a damping ratio"),
        (lambda: design_p_damping(Plant.from_tf([1.0], [1.0, 1.0], 0.1), 0.7), "dead time"),
        (lambda: design_p_damping(Plant.from_tf([1.0], [1.0, 1.0]), 0.7), "never crosses"),
        # Only a positive-feedback gain would damp this pair; the locus runs over K > 0.
        (lambda: design_p_damping(Plant.from_tf([1.0], [1.0, 0.2, 1.0]), 0.7), "never crosses"),
        (lambda: design_pi_root_locus(SPEED, 120.0, 1.0), "overshoot must be a percentage"),
        (lambda: design_pi_root_locus(SPEED, 5.0, -1.0), "settling_time must be a positive"),
        (lambda: design_pi_root_locus(SPEED, 5.0, 1.0, band=0.0), "band must be a percentage"),
        (
            lambda: design_pi_root_locus(Plant.from_tf([1.0], [1.0, 4.0, 6.0, 4.0, 1.0]), 5.0, 0.5),
            "unstable|angle condition",
        ),
        (lambda: design_pi_root_locus(Plant.from_tf([1.0], [1.0, 2.0, 2.0]), 5.0, 0.3), "angle condition"),
        (lambda: design_pi_root_locus(Plant.from_tf([1.0], [1.0, 4.0, 3.0]), 10.0, 2.0), "structure='p'"),
        (lambda: design_pi_root_locus(SPEED, 5.0, 1.0, dominant_pole=1 + 1j), "left half-plane"),
    ],
    ids=[
        "zeta",
        "delay",
        "no-crossing",
        "lightly-damped",
        "overshoot",
        "settling",
        "band",
        "high-order",
        "angle",
        "zero-at-origin",
        "pole",
    ],
)
def test_root_locus_not_applicable(call, match: str) -> None:
    with pytest.raises(NotApplicableError, match=match):
        call()
