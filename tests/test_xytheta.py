"""Tests of the X–Y–θ stage model (the thesis chapter's eqs. 4-1..4-29, corrected).

References are built here from the chapter's formulas (eqs. 4-4..4-6, 4-17..4-19,
4-21..4-29 with a_2 = 2 k_x / M and c_2 = k_uθ d_θ / I), from closed-form
second-order facts (|λ| = ω_n, Re λ = -ζ ω_n) and from finite differences;
none of them calls the module's own assembly.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from pidsynth.errors import PlantError
from pidsynth.plant.xytheta import (
    PHYSICAL_PARAMETERS,
    CoilWinding,
    XYThetaLags,
    XYThetaParameters,
    default_allocation,
    xytheta_plant,
    xytheta_symbolic,
    xytheta_transfer_functions,
)
from pidsynth.units import parse_quantity

OMEGA = np.array([1.0, 100.0, 300.0, 316.0, 331.0, 379.0, 1000.0, 1e4])
SQRT2_2 = math.sqrt(2) / 2


def random_parameters(seed: int) -> XYThetaParameters:
    """Parameters drawn around the defaults (each within a factor 0.5..2), all force constants explicit."""
    rng = np.random.default_rng(seed)
    base = XYThetaParameters().as_dict()
    return XYThetaParameters(**{k: v * float(rng.uniform(0.5, 2.0)) for k, v in base.items()})


def seed_response(p: XYThetaParameters, s: np.ndarray, scale=(1e6, 1e6, 1e3)) -> np.ndarray:
    """G(s) from the chapter's transfer functions 4-21..4-29 with the signs of eqs. 4-4..4-6, shape (3, 3, N)."""
    M, inertia = p.mass, p.inertia
    kux, kuy, kut = p.force_constant_x, p.force_constant_y, p.force_constant_theta
    a3, a2, a1, a0 = 2 * p.damping_x / M, 2 * p.stiffness_x / M, kux / M, math.sqrt(2) * kut / (2 * M)
    b3, b2, b1, b0 = 2 * p.damping_y / M, 2 * p.stiffness_y / M, kuy / M, math.sqrt(2) * kut / (2 * M)
    c4, c3 = p.damping_theta / inertia, p.stiffness_theta / inertia
    c2, c1, c0 = kut * p.lever_theta / inertia, kux * p.lever_x / inertia, kuy * p.lever_y / inertia
    dx, dy, dt = s**2 + a3 * s + a2, s**2 + b3 * s + b2, s**2 + c4 * s + c3
    zero = np.zeros_like(s)
    G = np.array(
        [
            [a1 / dx, zero, -a0 / dx],
            [zero, b1 / dy, b0 / dy],
            [c1 / dt, -c0 / dt, c2 / dt],
        ]
    )
    return np.asarray(scale)[:, None, None] * G


def allocation_response(p: XYThetaParameters, allocation: np.ndarray, s: np.ndarray) -> np.ndarray:
    """G(s) = diag(scale) diag(1/(M Δx), 1/(M Δy), 1/(I Δθ)) · allocation."""
    dx = p.mass * s**2 + 2 * p.damping_x * s + 2 * p.stiffness_x
    dy = p.mass * s**2 + 2 * p.damping_y * s + 2 * p.stiffness_y
    dt = p.inertia * s**2 + p.damping_theta * s + p.stiffness_theta
    inverse = np.array([1e6 / dx, 1e6 / dy, 1e3 / dt])
    return inverse[:, None, :] * np.asarray(allocation)[:, :, None]


# ---------------------------------------------------------------------- defaults
def test_default_parameters_are_documented_values() -> None:
    p = XYThetaParameters()
    assert p.as_dict() == {
        "mass": 0.4,
        "inertia": 2.5e-4,
        "stiffness_x": 2.0e4,
        "stiffness_y": 2.2e4,
        "stiffness_theta": 36.0,
        "damping_x": 2.5,
        "damping_y": 2.5,
        "damping_theta": 6e-3,
        "force_constant_x": 3.0,
        "force_constant_y": 3.0,
        "force_constant_theta": 3.0,
        "lever_x": 0.02,
        "lever_y": 0.02,
        "lever_theta": 0.025,
    }
    # the ranges asked of a plausible stage: resonances 30–80 Hz, ζ 0.01–0.05
    for w in p.natural_frequencies().values():
        assert 30 <= w / (2 * math.pi) <= 80
    for zeta in p.damping_ratios().values():
        assert 0.01 <= zeta <= 0.05


def test_units_parse_in_their_dimension() -> None:
    units, dimensions = XYThetaParameters.units(), XYThetaParameters.dimensions()
    assert tuple(units) == PHYSICAL_PARAMETERS
    assert len(PHYSICAL_PARAMETERS) == 14
    for name, unit in units.items():
        assert parse_quantity(f"2 {unit}", dimensions[name]) == 2.0
    assert XYThetaParameters.symbols()["mass"] == "M"


def test_default_static_gains_by_hand() -> None:
    # x from u_x: k_ux / (2 k_x) = 3 / 4e4 m/A = 75 um/A; theta from u_theta: k_ut d_t / k_t = 0.075/36 rad/A
    gain = xytheta_plant().dc_gain()
    assert gain[0, 0] == pytest.approx(75.0, rel=1e-12)
    assert gain[2, 2] == pytest.approx(0.075 / 36 * 1e3, rel=1e-12)
    assert gain[0, 2] == pytest.approx(-SQRT2_2 * 3 / 4e4 * 1e6, rel=1e-12)
    assert gain[1, 0] == pytest.approx(0.0, abs=1e-12)


# ---------------------------------------------------------------------- against the thesis chapter
@pytest.mark.parametrize("seed", [None, 1, 2, 3])
def test_frequency_response_matches_seed_transfer_functions(seed: int | None) -> None:
    p = XYThetaParameters() if seed is None else random_parameters(seed)
    got = xytheta_plant(p).frequency_response(OMEGA)
    np.testing.assert_allclose(got, seed_response(p, 1j * OMEGA), rtol=1e-10, atol=1e-12 * np.abs(got).max())


def test_custom_allocation_replaces_the_default() -> None:
    p = random_parameters(7)
    allocation = np.array([[2.0, 0.1, 0.3], [-0.2, 2.5, 0.0], [0.01, 0.02, 0.05]])
    got = xytheta_plant(p, allocation=allocation).frequency_response(OMEGA)
    np.testing.assert_allclose(got, allocation_response(p, allocation, 1j * OMEGA), rtol=1e-10)


def test_default_allocation_is_eqs_4_4_to_4_6() -> None:
    p = random_parameters(11)
    kx, ky, kt = p.force_constant_x, p.force_constant_y, p.force_constant_theta
    expected = [
        [kx, 0.0, -SQRT2_2 * kt],
        [0.0, ky, SQRT2_2 * kt],
        [kx * p.lever_x, -ky * p.lever_y, kt * p.lever_theta],
    ]
    np.testing.assert_allclose(default_allocation(p), expected, rtol=1e-15)
    # and the plant built from it equals the plant with the same allocation passed explicitly
    np.testing.assert_allclose(xytheta_plant(p).B, xytheta_plant(p, allocation=expected).B, rtol=1e-15)


def test_transfer_function_coefficients_at_defaults() -> None:
    # hand arithmetic from the documented defaults
    expected = {
        "a3": 12.5,
        "a2": 1e5,
        "a1": 7.5,
        "a0": math.sqrt(2) * 3 / 0.8,
        "b3": 12.5,
        "b2": 1.1e5,
        "b1": 7.5,
        "b0": math.sqrt(2) * 3 / 0.8,
        "c4": 24.0,
        "c3": 1.44e5,
        "c2": 300.0,
        "c1": 240.0,
        "c0": 240.0,
    }
    got = xytheta_transfer_functions()
    assert got.keys() == expected.keys()
    for key, value in expected.items():
        assert got[key] == pytest.approx(value, rel=1e-12), key


def test_characteristic_polynomial_is_product_of_axis_polynomials() -> None:
    p = random_parameters(5)
    A = xytheta_plant(p).A
    axes = [
        [1.0, 2 * p.damping_x / p.mass, 2 * p.stiffness_x / p.mass],
        [1.0, 2 * p.damping_y / p.mass, 2 * p.stiffness_y / p.mass],
        [1.0, p.damping_theta / p.inertia, p.stiffness_theta / p.inertia],
    ]
    expected = np.polymul(np.polymul(axes[0], axes[1]), axes[2])
    np.testing.assert_allclose(np.poly(A), expected, rtol=1e-9)


@pytest.mark.parametrize("seed", [None, 21, 22])
def test_resonances_and_damping_from_poles(seed: int | None) -> None:
    p = XYThetaParameters() if seed is None else random_parameters(seed)
    poles = xytheta_plant(p).poles()
    upper = sorted(poles[poles.imag > 0], key=lambda z: abs(z))
    expected = sorted(
        [
            (math.sqrt(2 * p.stiffness_x / p.mass), p.damping_x / math.sqrt(2 * p.stiffness_x * p.mass)),
            (math.sqrt(2 * p.stiffness_y / p.mass), p.damping_y / math.sqrt(2 * p.stiffness_y * p.mass)),
            (
                math.sqrt(p.stiffness_theta / p.inertia),
                p.damping_theta / (2 * math.sqrt(p.stiffness_theta * p.inertia)),
            ),
        ]
    )
    assert len(upper) == 3
    for pole, (wn, zeta) in zip(upper, expected):
        assert abs(pole) == pytest.approx(wn, rel=1e-12)
        assert -pole.real / abs(pole) == pytest.approx(zeta, rel=1e-9)
    assert sorted(p.natural_frequencies().values()) == pytest.approx([e[0] for e in expected], rel=1e-15)


@pytest.mark.parametrize("seed", [None, 31, 32, 33])
def test_open_loop_stable_per_routh(seed: int | None) -> None:
    # Routh-Hurwitz for s^2 + a s + b: stable iff a > 0 and b > 0 (seed: a_2, a_3, b_2, b_3, c_3, c_4 > 0)
    p = XYThetaParameters() if seed is None else random_parameters(seed)
    tf = xytheta_transfer_functions(p)
    assert all(tf[k] > 0 for k in ("a2", "a3", "b2", "b3", "c3", "c4"))
    plant = xytheta_plant(p)
    assert plant.is_stable()
    assert np.all(plant.poles().real < 0)


def test_transfer_functions_reproduce_the_model() -> None:
    p = random_parameters(41)
    tf = xytheta_transfer_functions(p)
    s = 1j * OMEGA
    dt = s**2 + tf["c4"] * s + tf["c3"]
    G = xytheta_plant(p, output_scale=(1, 1, 1)).frequency_response(OMEGA)
    np.testing.assert_allclose(G[2, 0], tf["c1"] / dt, rtol=1e-10)
    np.testing.assert_allclose(G[2, 1], -tf["c0"] / dt, rtol=1e-10)
    np.testing.assert_allclose(G[2, 2], tf["c2"] / dt, rtol=1e-10)
    np.testing.assert_allclose(G[0, 2], -tf["a0"] / (s**2 + tf["a3"] * s + tf["a2"]), rtol=1e-10)


# ---------------------------------------------------------------------- labels, scaling
def test_signal_names_units_and_state_order() -> None:
    plant = xytheta_plant()
    assert plant.input_names == ("u_x", "u_y", "u_theta")
    assert plant.output_names == ("x", "y", "theta")
    assert plant.input_units == ("A", "A", "A")
    assert plant.output_units == ("um", "um", "mrad")
    # states (x, x', y, y', theta, theta'): outputs read states 0, 2, 4
    np.testing.assert_array_equal(plant.C, np.diag([1e6, 1e6, 1e3]) @ np.eye(6)[[0, 2, 4]])
    np.testing.assert_array_equal(plant.D, np.zeros((3, 3)))


@pytest.mark.parametrize(
    ("scale", "units"),
    [
        ((1.0, 1.0, 1.0), ("m", "m", "rad")),
        ((1e3, 1e9, 1e6), ("mm", "nm", "urad")),
        ((2.0, 1e6, 1e3), ("0.5 m", "um", "mrad")),
    ],
)
def test_output_scale(scale, units) -> None:
    p = random_parameters(3)
    plant = xytheta_plant(p, output_scale=scale)
    assert plant.output_units == units
    np.testing.assert_allclose(plant.frequency_response(OMEGA), seed_response(p, 1j * OMEGA, scale), rtol=1e-10)


# ---------------------------------------------------------------------- coils
def test_force_constant_from_winding_eq_4_13() -> None:
    coil = CoilWinding(turns=200, wire_length=0.015, flux_density=0.8)
    assert coil.force_constant == pytest.approx(2 * 200 * 0.015 * 0.8, rel=1e-15)
    p = XYThetaParameters(coil_x=coil)
    assert p.force_constant_x == pytest.approx(4.8, rel=1e-15)
    assert p.force_constant_y == pytest.approx(3.0, rel=1e-15)


def test_force_constant_wins_over_winding() -> None:
    p = XYThetaParameters(force_constant_x=4.0, coil_x=CoilWinding(100, 0.01, 0.5))
    assert p.force_constant_x == 4.0
    assert p.replace(coil_x=CoilWinding(1, 1, 1)).force_constant_x == 4.0
    assert XYThetaParameters(force_constant_y=2.0, coil_y=None).force_constant_y == 2.0


def test_replace_recomputes_coil_derived_force_constants() -> None:
    p = XYThetaParameters()
    q = p.replace(coil_theta=CoilWinding(100, 0.02, 0.5))
    assert q.force_constant_theta == pytest.approx(2.0, rel=1e-15)
    assert q.replace(mass=0.5).force_constant_theta == pytest.approx(2.0, rel=1e-15)
    assert q.mass == 0.4 and q.replace(mass=0.5).mass == 0.5


def test_as_dict_round_trip() -> None:
    p = random_parameters(9)
    assert XYThetaParameters(**p.as_dict()).as_dict() == p.as_dict()


# ---------------------------------------------------------------------- symbolic model
@pytest.mark.parametrize("seed", [51, 52, 53])
def test_symbolic_agrees_with_numeric(seed: int) -> None:
    p = random_parameters(seed)
    lags = XYThetaLags(amplifier_time_constant=2e-4, sensor_time_constant=(1e-4, 0.0, 5e-5), computation_delay=1e-4)
    model = xytheta_symbolic(lags=lags)
    assert model.parameter_names == PHYSICAL_PARAMETERS
    numeric = xytheta_plant(p, lags=lags)
    from_symbols = model.numeric(p.as_dict())
    for name in "ABCD":
        np.testing.assert_allclose(getattr(from_symbols, name), getattr(numeric, name), rtol=1e-14, atol=0)
    assert from_symbols.input_delay == numeric.input_delay == (1e-4,) * 3
    # the casadi Function itself, called by parameter name
    out = model.function(**p.as_dict())
    np.testing.assert_allclose(np.asarray(out["B"].full()), numeric.B, rtol=1e-14)


def test_symbolic_subset_keeps_other_parameters_fixed() -> None:
    base = random_parameters(61)
    model = xytheta_symbolic(["mass", "stiffness_theta"], parameters=base)
    assert set(model.symbols) == {"mass", "stiffness_theta"}
    plant = model.numeric({"mass": 0.7})
    reference = xytheta_plant(base.replace(mass=0.7))
    np.testing.assert_allclose(plant.A, reference.A, rtol=1e-14)
    np.testing.assert_allclose(plant.B, reference.B, rtol=1e-14)
    assert model.vector.shape == (2, 1)


def test_jacobian_of_A_with_respect_to_mass_matches_finite_difference() -> None:
    import casadi as ca

    p = XYThetaParameters()
    model = xytheta_symbolic(["mass"], parameters=p)
    jac = ca.Function("dA_dmass", [model.symbols["mass"]], [ca.jacobian(model.A, model.symbols["mass"])])
    dA = np.asarray(jac(p.mass).full()).reshape(6, 6, order="F")  # casadi vectorises column-major
    h = 1e-6 * p.mass
    fd = (xytheta_plant(p.replace(mass=p.mass + h)).A - xytheta_plant(p.replace(mass=p.mass - h)).A) / (2 * h)
    np.testing.assert_allclose(dA, fd, rtol=1e-6, atol=1e-6 * np.abs(fd).max())
    # closed form: d/dM of -2 k_x / M is 2 k_x / M^2
    assert dA[1, 0] == pytest.approx(2 * p.stiffness_x / p.mass**2, rel=1e-12)
    assert dA[5, 4] == 0.0  # the theta axis does not depend on the mass


def test_jacobian_of_B_with_respect_to_lever_arm() -> None:
    import casadi as ca

    p = XYThetaParameters()
    model = xytheta_symbolic(["lever_y"], parameters=p)
    dB = ca.evalf(ca.substitute(ca.jacobian(model.B, model.symbols["lever_y"]), model.symbols["lever_y"], p.lever_y))
    dB = np.asarray(dB.full()).reshape(6, 3, order="F")
    expected = np.zeros((6, 3))
    expected[5, 1] = -p.force_constant_y / p.inertia  # tau = ... - k_uy d_y u_y
    np.testing.assert_allclose(dB, expected, rtol=1e-14)


# ---------------------------------------------------------------------- lags
def test_lags_add_states_and_poles() -> None:
    p = XYThetaParameters()
    lags = XYThetaLags(amplifier_time_constant=(1e-3, 2e-3, 0.0), sensor_time_constant=(0.0, 0.0, 5e-4))
    plant = xytheta_plant(p, lags=lags)
    assert plant.nstates == 6 + 2 + 1
    bare = xytheta_plant(p).poles()
    extra = sorted(np.real(np.setdiff1d(np.round(plant.poles(), 6), np.round(bare, 6))))
    assert extra == pytest.approx([-2000.0, -1000.0, -500.0], rel=1e-9)


def test_lags_match_plant_series_lags_and_formula() -> None:
    p = random_parameters(71)
    lags = XYThetaLags(
        amplifier_time_constant=(1e-3, 0.0, 3e-4),
        sensor_time_constant=(2e-4, 1e-4, 0.0),
        computation_delay=(1e-4, 2e-4, 0.0),
    )
    plant = xytheta_plant(p, lags=lags)
    reference = (
        xytheta_plant(p)
        .series_input_lag([1e-3, 0.0, 3e-4])
        .series_output_lag([2e-4, 1e-4, 0.0])
        .with_delay(input_delay=[1e-4, 2e-4, 0.0])
    )
    for name in "ABCD":
        np.testing.assert_allclose(getattr(plant, name), getattr(reference, name), rtol=1e-14, atol=0)
    assert plant.input_delay == pytest.approx((1e-4, 2e-4, 0.0))
    s = 1j * OMEGA
    amp = 1 / (np.array([1e-3, 0.0, 3e-4])[:, None] * s + 1)
    sensor = 1 / (np.array([2e-4, 1e-4, 0.0])[:, None] * s + 1)
    delay = np.exp(-np.array([1e-4, 2e-4, 0.0])[:, None] * s)
    expected = sensor[:, None, :] * seed_response(p, s) * (amp * delay)[None, :, :]
    np.testing.assert_allclose(plant.frequency_response(OMEGA), expected, rtol=1e-10)


def test_symbolic_with_lags_has_same_shape() -> None:
    lags = XYThetaLags(amplifier_time_constant=1e-3, sensor_time_constant=1e-4)
    model = xytheta_symbolic(["mass"], lags=lags)
    assert model.A.shape == (12, 12)
    assert model.B.shape == (12, 3)
    assert model.C.shape == (3, 12)


# ---------------------------------------------------------------------- bad input
BAD_PARAMETERS = [
    ({"mass": 0.0}, r"mass must be finite and > 0 kg"),
    ({"mass": -0.4}, r"mass must be finite and > 0 kg"),
    ({"inertia": float("nan")}, r"inertia must be finite"),
    ({"stiffness_x": float("inf")}, r"stiffness_x must be finite and > 0 N/m"),
    ({"damping_theta": 0.0}, r"damping_theta must be finite and > 0 N\*m\*s/rad"),
    ({"force_constant_y": -3.0}, r"force_constant_y must be finite and > 0 N/A"),
    ({"lever_x": -0.01}, r"lever_x must be finite and >= 0 m"),
    ({"mass": "heavy"}, r"mass must be a number in kg, found str"),
    ({"mass": True}, r"mass must be a number in kg, found bool"),
    ({"coil_x": None}, r"needs force_constant_x \(N/A\) or coil_x"),
    ({"coil_y": 3.0}, r"coil_y must be a CoilWinding"),
]


@pytest.mark.parametrize(("changes", "pattern"), BAD_PARAMETERS)
def test_bad_parameters(changes: dict, pattern: str) -> None:
    with pytest.raises(PlantError, match=pattern):
        XYThetaParameters(**changes)


def test_zero_lever_arm_is_allowed() -> None:
    plant = xytheta_plant(XYThetaParameters(lever_x=0.0, lever_y=0.0))
    gain = plant.dc_gain()
    assert gain[2, 0] == 0.0 and gain[2, 1] == 0.0


BAD_CALLS = [
    (lambda: CoilWinding(turns=0, wire_length=0.02, flux_density=0.5), r"turns must be finite and > 0"),
    (lambda: CoilWinding(turns=10, wire_length=0.02, flux_density=-1), r"flux_density must be finite and > 0 T"),
    (lambda: XYThetaLags(amplifier_time_constant=-1e-3), r"amplifier_time_constant must be finite and >= 0 s"),
    (lambda: XYThetaLags(sensor_time_constant=(1e-3, 1e-3)), r"one value or three"),
    (lambda: XYThetaLags(computation_delay=float("nan")), r"computation_delay must be finite"),
    (lambda: xytheta_plant(allocation=np.eye(2)), r"must be 3x3"),
    (lambda: xytheta_plant(allocation=[[1, 0, 0], [0, 1, 0], [0, 0, np.nan]]), r"must be finite"),
    (lambda: xytheta_plant(allocation="identity"), r"3x3 numeric matrix"),
    (lambda: xytheta_plant(output_scale=(1e6, -1e6, 1e3)), r"output_scale must be three positive"),
    (lambda: xytheta_plant(output_scale=(1e6, 1e6)), r"output_scale must be three positive"),
    (lambda: xytheta_plant({"mass": 0.4}), r"parameters must be XYThetaParameters"),
    (lambda: xytheta_plant(lags=0.001), r"lags must be XYThetaLags"),
    (lambda: XYThetaParameters().replace(weight=1.0), r"unknown X–Y–θ parameter\(s\) \['weight'\]"),
    (lambda: XYThetaParameters().replace(mass=-1.0), r"mass must be finite and > 0"),
    (lambda: xytheta_symbolic(["mass", "volume"]), r"unknown X–Y–θ parameter\(s\) \['volume'\]"),
    (lambda: xytheta_symbolic(["mass", "mass"]), r"duplicates"),
    (lambda: xytheta_symbolic(["mass"]).numeric({"inertia": 1e-4}), r"\['inertia'\] are not symbols"),
    (lambda: xytheta_symbolic(["mass"]).numeric({"mass": 0.0}), r"mass must be finite and > 0"),
]


@pytest.mark.parametrize(("call", "pattern"), BAD_CALLS)
def test_bad_calls(call, pattern: str) -> None:
    with pytest.raises(PlantError, match=pattern):
        call()
