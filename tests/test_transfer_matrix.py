"""Transfer-matrix plants with a dead time per element (Plant.from_transfer_matrix, delay channels).

The reference plant is the Wood–Berry distillation column (R. K. Wood and M. W. Berry,
"Terminal composition control of a binary distillation column", Chem. Eng. Sci. 28, 1707-1717,
1973), time in minutes; its delays 1, 3, 7, 3 cannot be written as input plus output delays.
"""

from __future__ import annotations

import control
import numpy as np
import pytest

from pidsynth.analysis.margins import zoh_response
from pidsynth.errors import PlantError
from pidsynth.plant.lti import Plant

#: (gain, time constant, dead time) of each element, row = output (XD, XB), column = input (R, S)
WOOD_BERRY = (((12.8, 16.7, 1.0), (-18.9, 21.0, 3.0)), ((6.6, 10.9, 7.0), (-19.4, 14.4, 3.0)))


def wood_berry() -> Plant:
    rows = [[Plant.from_tf([k], [tau, 1.0], theta) for k, tau, theta in row] for row in WOOD_BERRY]
    return Plant.from_transfer_matrix(rows, input_names=("R", "S"), output_names=("XD", "XB"))


def reference_response(omega: np.ndarray) -> np.ndarray:
    """python-control's response of each element times exp(-j w theta)."""
    out = np.empty((2, 2, omega.size), dtype=complex)
    for i, row in enumerate(WOOD_BERRY):
        for j, (k, tau, theta) in enumerate(row):
            element = control.tf([k], [tau, 1.0])
            out[i, j] = np.asarray(element(1j * omega)).ravel() * np.exp(-1j * omega * theta)
    return out


def fine_simulation(u_of_t, t_end: float, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Outputs of the column for inputs ``u_of_t(t) -> (R, S)``: RK4 per element on the step h."""
    t = np.arange(0.0, t_end + h / 2, h)
    x = np.zeros((2, 2))
    y = np.zeros((2, t.size))
    for n, tn in enumerate(t):
        y[:, n] = x.sum(axis=1)
        for i, row in enumerate(WOOD_BERRY):
            for j, (k, tau, theta) in enumerate(row):

                def f(s: float, xv: float, k=k, tau=tau, theta=theta, j=j) -> float:
                    return (-xv + k * u_of_t(s - theta)[j]) / tau

                k1 = f(tn, x[i, j])
                k2 = f(tn + h / 2, x[i, j] + h / 2 * k1)
                k3 = f(tn + h / 2, x[i, j] + h / 2 * k2)
                k4 = f(tn + h, x[i, j] + h * k3)
                x[i, j] += h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return t, y


def test_realization_is_small_and_keeps_every_delay() -> None:
    plant = wood_berry()
    assert plant.nstates == 4  # the sum of the element orders
    assert plant.ninputs == 2 and plant.noutputs == 2 and plant.nchannels == 4
    np.testing.assert_array_equal(plant.element_delays(), [[1.0, 3.0], [7.0, 3.0]])
    assert plant.total_delay(1, 0) == 7.0


def test_frequency_response_is_each_element_times_its_own_delay() -> None:
    w = np.logspace(-3, 1.5, 200)
    np.testing.assert_allclose(wood_berry().frequency_response(w), reference_response(w), rtol=1e-12, atol=1e-12)


def test_from_python_control_with_a_delay_matrix() -> None:
    num = [[[k] for k, _, _ in row] for row in WOOD_BERRY]
    den = [[[tau, 1.0] for _, tau, _ in row] for row in WOOD_BERRY]
    delays = [[theta for _, _, theta in row] for row in WOOD_BERRY]
    plant = Plant.from_transfer_matrix(control.tf(num, den), delays=delays)
    w = np.logspace(-2, 1, 30)
    np.testing.assert_allclose(plant.frequency_response(w), reference_response(w), rtol=1e-12, atol=1e-12)


def test_dc_gain_and_elements() -> None:
    plant = wood_berry()
    np.testing.assert_allclose(plant.dc_gain(), [[12.8, -18.9], [6.6, -19.4]], rtol=1e-12)
    for i, row in enumerate(WOOD_BERRY):
        for j, (k, tau, theta) in enumerate(row):
            element = plant.subsystem(i, j)
            assert element.input_map is None and element.nstates == 1
            assert element.input_delay == (theta,)
            num, den = element.tf()
            np.testing.assert_allclose(num[-1] / den[-1], k, rtol=1e-12)
            np.testing.assert_allclose(den[0] / den[-1], tau, rtol=1e-12)


@pytest.mark.parametrize("dt", [1.0, 0.3, 2.5])  # delays whole, fractional and shorter than a sample
def test_sampled_model_matches_a_fine_step_simulation(dt: float) -> None:
    plant = wood_berry()
    sampled = plant.discretize(dt)
    steps = round(60.0 / dt)
    k = np.arange(steps)
    # a staircase on both inputs, held over each sample (what a ZOH actuator does)
    u = np.vstack([np.where(k >= 2, 1.0, 0.0), np.where(k >= 5, -0.5, 0.0) + np.where(k >= 30, 0.8, 0.0)])

    def u_of_t(s: float) -> np.ndarray:
        index = int(np.floor(s / dt + 1e-9))
        return u[:, index] if 0 <= index < steps else np.zeros(2)

    y = sampled.simulate(u)
    h = dt / 100
    _t, fine = fine_simulation(u_of_t, (steps - 1) * dt, h)
    at_samples = fine[:, ::100][:, :steps]
    np.testing.assert_allclose(y, at_samples, atol=2e-3 * np.abs(fine).max())
    np.testing.assert_allclose(
        zoh_response(plant, dt)(np.logspace(-2, 0, 20)), sampled.frequency_response(np.logspace(-2, 0, 20)), atol=1e-12
    )


def test_continuous_step_response_matches_the_fine_simulation() -> None:
    plant = wood_berry()
    t = np.linspace(0.0, 50.0, 501)
    step = plant.step_response(t, input=1)
    _, fine = fine_simulation(lambda s: np.array([0.0, 1.0 if s >= 0 else 0.0]), 50.0, 0.01)
    np.testing.assert_allclose(step, fine[:, ::10], atol=1e-3 * np.abs(fine).max())


def test_pade_and_lags_keep_the_element_structure() -> None:
    plant = wood_berry()
    w = np.logspace(-3, -0.8, 40)  # up to w*theta = 1.1 for the longest delay (7 min), where Pade(4) holds
    reference = reference_response(w)
    pade = plant.pade(4)
    assert pade.input_map is None and not pade.has_delay
    np.testing.assert_allclose(pade.frequency_response(w), reference, rtol=1e-5, atol=1e-6)
    lagged = plant.series_input_lag([2.0, 0.0])
    factor = np.vstack([1 / (2j * w + 1), np.ones_like(w)])
    np.testing.assert_allclose(lagged.frequency_response(w), reference * factor[None], rtol=1e-12, atol=1e-12)
    sensed = plant.series_output_lag([0.0, 3.0])
    factor = np.vstack([np.ones_like(w), 1 / (3j * w + 1)])
    np.testing.assert_allclose(sensed.frequency_response(w), reference * factor[:, None], rtol=1e-12, atol=1e-12)
    later = plant.with_delay(input_delay=[0.5, 0.0])
    np.testing.assert_array_equal(later.element_delays(), [[1.5, 3.0], [7.5, 3.0]])


def test_column_constant_delays_give_an_ordinary_plant() -> None:
    rows = [
        [Plant.from_tf([1.0], [1.0, 1.0], 2.0), Plant.from_tf([2.0], [3.0, 1.0], 0.5)],
        [Plant.from_tf([3.0], [2.0, 1.0], 2.0), 0],
    ]
    plant = Plant.from_transfer_matrix(rows)
    assert plant.input_map is None
    assert plant.input_delay == (2.0, 0.5)
    assert plant.nstates == 3
    assert np.isnan(plant.element_delays()[1, 1])
    np.testing.assert_array_equal(plant.frequency_response([0.3])[1, 1], [0.0])


@pytest.mark.parametrize(
    ("rows", "delays", "match"),
    [
        ([], None, "non-empty list of rows"),
        ([[Plant.from_tf([1], [1, 1])], [Plant.from_tf([1], [1, 1]), 0]], None, "rows must be equal"),
        ([[Plant.from_tf([1], [1, 1]), 0], [Plant.from_tf([1], [1, 1]), 0]], None, r"input column\(s\) \[1\]"),
        ([["1/(s+1)"]], None, "expected a SISO Plant or 0, found str"),
        ([[Plant.from_tf([1], [1, 1])]], [[1.0]], "delays= is for a python-control TransferFunction"),
    ],
)
def test_bad_transfer_matrices(rows, delays, match: str) -> None:
    with pytest.raises(PlantError, match=match):
        Plant.from_transfer_matrix(rows, delays=delays)


def test_bad_input_map() -> None:
    with pytest.raises(PlantError, match=r"inputs \[1\] feed no channel"):
        Plant(np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((1, 0)), np.ones((1, 2)), input_map=(0, 2))
    with pytest.raises(PlantError, match="one input index per column"):
        Plant(np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((1, 0)), np.ones((1, 2)), input_map=(0,))


def test_selecting_inputs_drops_the_states_only_they_reach() -> None:
    plant = wood_berry()
    feed = Plant.from_transfer_matrix(
        [[Plant.from_tf([3.8], [14.9, 1.0], 8.1)], [Plant.from_tf([4.9], [13.2, 1.0], 3.4)]], input_names=("F",)
    )
    both = plant.with_inputs(feed)
    assert (both.ninputs, both.nstates) == (3, 6)
    w = np.logspace(-2, 0, 9)
    manipulated = both.select_inputs([0, 1])
    assert manipulated.nstates == 4
    np.testing.assert_allclose(manipulated.frequency_response(w), reference_response(w), rtol=1e-12)
    alone = both.select_inputs([2])
    assert (alone.ninputs, alone.nstates, alone.input_names) == (1, 2, ("F",))
    np.testing.assert_allclose(alone.frequency_response(w)[:, 0], both.frequency_response(w)[:, 2], rtol=1e-12)
    with pytest.raises(PlantError, match=r"expected distinct input indices in 0\.\.2, found \[1, 1\]"):
        both.select_inputs([1, 1])
