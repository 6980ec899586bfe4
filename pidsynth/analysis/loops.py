"""Analysis of one SISO loop ``L = C·P``: margins, poles and step responses.

:func:`analyze_loop` is what ``pidsynth analyze`` prints. It combines the
margin computation of :mod:`pidsynth.analysis.margins`, the closed loops of
:mod:`pidsynth.analysis.closedloop` and the step metrics of
:mod:`pidsynth.analysis.step`. Without a controller, ``C = 1``.

How the closed-loop step is simulated
-------------------------------------
* ``sample_time`` given: the real sampled-data loop, i.e. the exact ZOH plant
  ``plant.discretize(T)`` (dead time included) in feedback with the
  controller's recurrence at T (method as given). Poles are in the z-plane.
* continuous, no dead time: the continuous closed loop in state space,
  sampled exactly (matrix exponential) on a uniform grid; the grid step only
  sets the time resolution of the metrics. Poles are in the s-plane.
* continuous with dead time: the exact ZOH plant at a fine step ``h`` in
  feedback with the controller discretized at ``h`` by Tustin, with
  ``h = 1/(20 w)``, ``w`` the fastest of the two crossover frequencies, the
  sensitivity peak and the controller's derivative-filter pole ``1/tf`` (a
  filter pole left under-sampled makes the derivative kick, and so the
  overshoot, too large; the ZOH model is exact for any ``h``, a fractional
  dead time included; ``h`` is enlarged if the dead time would need more than
  2000 samples). The hold of the fine loop lags the continuous controller
  output by ``h/2`` on average, so the fine plant's dead time is shortened by
  ``h/2`` (at most to zero): the simulated metrics then converge as ``h^2``
  instead of ``h``. The reported poles are
  ``ln(z)/h`` of that loop's poles: the dominant roots of the delay system's
  characteristic equation (it has infinitely many); poles at ``z = 0`` (the
  delay line) are left out.

The horizon is ten time constants of the slowest closed-loop pole (at most
200 000 samples), so the step has settled unless the loop is nearly unstable.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import scipy

from pidsynth.analysis.closedloop import ClosedLoopSystem, continuous_closed_loop, discrete_closed_loop
from pidsynth.analysis.margins import Margins, loop_response, stability_margins
from pidsynth.analysis.step import StepInfo, step_info
from pidsynth.controller.discretize import Recurrence, discretize_pid
from pidsynth.controller.gains import PIDGains
from pidsynth.errors import NotApplicableError, PlantError
from pidsynth.json_numbers import json_value
from pidsynth.plant.lti import Plant

__all__ = ["LoopAnalysis", "analyze_loop", "json_value"]

_MAX_SAMPLES = 200_000
_GRID = 5_000
_DECAY_TIMES = 10.0
_MAX_DELAY_SAMPLES = 2_000


@dataclass(frozen=True)
class LoopAnalysis:
    """Everything ``pidsynth analyze`` reports about one loop.

    Attributes
    ----------
    margins
        Gain, phase and delay margins and sensitivity peaks of ``L = C·P``.
    closed_loop_poles
        Closed-loop poles (complex): s-plane, or z-plane when ``pole_plane == "z"``.
    pole_plane
        ``"s"``, ``"z"``, or ``"s-from-fine-sampling"`` (continuous loop with dead time).
    stable
        Whether the closed loop is asymptotically stable.
    closed_loop_step, closed_loop_step_reason
        Metrics of the response to a unit reference step, or None and why.
    open_loop_step, open_loop_step_reason
        Metrics of the plant's own unit step response (stable plants only), or None and why.
    sample_time
        The controller's sample time, None for a continuous loop.
    method
        The controller discretization of a sampled loop (``"tustin"`` for the fine simulation).
    simulation_step, horizon
        Grid step and length (s) of the closed-loop simulation (None without one).
    """

    margins: Margins
    closed_loop_poles: np.ndarray
    pole_plane: str
    stable: bool
    closed_loop_step: StepInfo | None
    closed_loop_step_reason: str | None
    open_loop_step: StepInfo | None
    open_loop_step_reason: str | None
    sample_time: float | None
    method: str | None
    simulation_step: float | None
    horizon: float | None

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready mapping (see :func:`json_value` for inf and nan)."""
        m = self.margins
        return json_value(
            {
                "margins": {
                    "gm": m.gm,
                    "gm_db": m.gm_db,
                    "pm": m.pm,
                    "wcg": m.wcg,
                    "wcp": m.wcp,
                    "ms": m.ms,
                    "w_ms": m.w_ms,
                    "mt": m.mt,
                    "w_mt": m.w_mt,
                    "delay_margin": m.delay_margin,
                },
                "open_loop_step": _step_dict(self.open_loop_step),
                "open_loop_step_reason": self.open_loop_step_reason,
                "closed_loop_step": _step_dict(self.closed_loop_step),
                "closed_loop_step_reason": self.closed_loop_step_reason,
                "closed_loop_poles": [[float(p.real), float(p.imag)] for p in self.closed_loop_poles],
                "pole_plane": self.pole_plane,
                "stable": self.stable,
                "sample_time": self.sample_time,
                "method": self.method,
                "simulation": {"step": self.simulation_step, "horizon": self.horizon},
            }
        )


def _step_dict(info: StepInfo | None) -> dict[str, Any] | None:
    if info is None:
        return None
    return {
        "rise_time": info.rise_time,
        "settling_time": info.settling_time,
        "overshoot": info.overshoot,
        "undershoot": info.undershoot,
        "peak": info.peak,
        "peak_time": info.peak_time,
        "steady_state": info.steady_state,
        "steady_state_error": info.steady_state_error,
        "settled": info.settled,
    }


def analyze_loop(
    plant: Plant,
    gains: PIDGains | None = None,
    *,
    sample_time: float | None = None,
    method: str = "tustin",
) -> LoopAnalysis:
    """Margins, closed-loop poles and step responses of ``L = C·P``.

    Parameters
    ----------
    plant
        A SISO continuous plant (dead time exact).
    gains
        The controller; None for ``C = 1``.
    sample_time
        None: the continuous loop; a sample time: the sampled-data loop with
        the controller's recurrence (see the module notes).
    method
        Controller discretization when ``sample_time`` is given.

    Raises
    ------
    PlantError
        For a plant that is not SISO.
    NotApplicableError
        When the controller cannot be discretized as asked (e.g. forward
        Euler with a derivative filter faster than ``dt/2``), or has a
        derivative without filter in a continuous loop.
    """
    if not isinstance(plant, Plant) or not plant.is_siso:
        shape = f"{plant.noutputs}x{plant.ninputs}" if isinstance(plant, Plant) else type(plant).__name__
        raise PlantError(
            f"the loop analysis needs a SISO plant, found {shape}; analyse one channel "
            "with plant.subsystem(output, input)"
        )
    controller = gains if gains is not None else PIDGains(kp=1.0)
    if controller.kd and controller.tf == 0 and (sample_time is None or method != "backward"):
        raise NotApplicableError(
            "the derivative has no filter (tf = 0), so the loop is improper; give tf "
            "(e.g. tf = td/10) or, with a sample time, use method 'backward'"
        )
    if sample_time is not None:
        _recurrence(controller, sample_time, method)  # refuse an impossible discretization up front
    margins = stability_margins(loop_response(plant, gains, dt=sample_time, method=method))

    if sample_time is not None:
        closed = discrete_closed_loop(
            plant.discretize(sample_time), [_recurrence(controller, sample_time, method)], [(0, 0)]
        )
        poles, plane, h = closed.poles(), "z", sample_time
        decay = _discrete_decay(poles, h)
    elif not plant.has_delay:
        closed = continuous_closed_loop(plant, [controller], [(0, 0)])
        poles, plane, h = closed.poles(), "s", None
        decay = -float(np.max(poles.real)) if poles.size else math.inf
    else:
        h = _fine_step(plant, margins, controller)
        closed = discrete_closed_loop(_held(plant, h).discretize(h), [_recurrence(controller, h, "tustin")], [(0, 0)])
        z = closed.poles()
        z = z[np.abs(z) > 1e-12]
        poles, plane = np.log(z.astype(complex)) / h, "s-from-fine-sampling"
        decay = _discrete_decay(z, h)
    stable = bool(np.all(np.abs(poles) < 1.0)) if plane == "z" else bool(np.all(np.real(poles) < 0.0))

    step: StepInfo | None = None
    reason: str | None = None
    horizon: float | None = None
    if not stable:
        reason = "the closed loop is unstable, so its step response grows without bound"
    else:
        t, horizon, h = _grid(decay, poles if plane == "s" else None, h, plant)
        if plane == "s-from-fine-sampling":
            y = _sparse_step(closed, t.size)
        else:
            response = closed.simulate(np.ones((1, t.size)), t=t if closed.dt is None else None)
            t, y = response.t, response.y[0]
        final = float(closed.dc_gain()[0, 0])
        step = step_info(t, y, final_value=final, reference=1.0)
    open_step, open_reason = _open_loop_step(plant)
    return LoopAnalysis(
        margins=margins,
        closed_loop_poles=np.asarray(poles, dtype=complex),
        pole_plane=plane,
        stable=stable,
        closed_loop_step=step,
        closed_loop_step_reason=reason,
        open_loop_step=open_step,
        open_loop_step_reason=open_reason,
        sample_time=sample_time,
        method=method if sample_time is not None else ("tustin" if plant.has_delay else None),
        simulation_step=h if stable else None,
        horizon=horizon,
    )


def _recurrence(gains: PIDGains, dt: float, method: str) -> Recurrence:
    try:
        return discretize_pid(gains, dt, method)
    except ValueError as exc:
        raise NotApplicableError(str(exc)) from exc


def _discrete_decay(z: np.ndarray, h: float) -> float:
    """Decay rate (1/s) of the slowest discrete pole."""
    if z.size == 0:
        return math.inf
    rho = float(np.max(np.abs(z)))
    return -math.log(rho) / h if rho > 0 else math.inf


def _fine_step(plant: Plant, margins: Margins, controller: PIDGains) -> float:
    """The fine step of a continuous loop with dead time (see the module notes)."""
    frequencies = [w for w in (margins.wcp, margins.wcg, margins.w_ms) if math.isfinite(w) and w > 0]
    if controller.kd and controller.tf > 0:
        # the controller's fastest pole: Tustin maps it well only when h is small against tf
        frequencies.append(1.0 / controller.tf)
    step = 1.0 / (20.0 * max(frequencies)) if frequencies else plant.total_delay(0, 0) / 20.0
    # the exact ZOH model holds the dead time as a shift register of L/h states
    return max(step, plant.total_delay(0, 0) / _MAX_DELAY_SAMPLES)


def _held(plant: Plant, h: float) -> Plant:
    """The plant whose ZOH model at ``h`` stands for the continuous loop: dead time shortened by h/2.

    A zero-order hold delays the controller output by half a sample on average; taking that time
    off the plant's own dead time makes the fine loop a second-order approximation of the continuous one.
    """
    # a SISO loop: the output delay adds to every channel's input delay (exact for one output)
    totals = [d + plant.output_delay[0] for d in plant.input_delay]
    shift = min(h / 2.0, *totals)
    return replace(plant, input_delay=tuple(d - shift for d in totals), output_delay=(0.0,))


def _sparse_step(closed: ClosedLoopSystem, samples: int) -> np.ndarray:
    """The unit reference step response of a discrete closed loop, ``y_k = C x_k + D``, ``x+ = A x + B``.

    The recurrence of :meth:`ClosedLoopSystem.simulate`, with A sparse: the fine loop of a dead time is
    mostly a shift register of L/h states, so a dense product per sample would cost (L/h)^2.
    """
    A = scipy.sparse.csr_matrix(closed.A)
    b = closed.B_r[:, 0].copy()
    c = closed.C_y[0].copy()
    d = float(closed.D_yr[0, 0])
    x = np.zeros(A.shape[0])
    y = np.empty(samples)
    for k in range(samples):
        y[k] = c @ x + d
        x = A @ x + b
    return y


def _grid(decay: float, s_poles: np.ndarray | None, h: float | None, plant: Plant) -> tuple[np.ndarray, float, float]:
    """Simulation times: ten decay times long, uniform."""
    if not math.isfinite(decay) or decay <= 0:
        # a static loop: any short record shows it
        decay = 1.0
    horizon = _DECAY_TIMES / decay + plant.total_delay(0, 0)
    if h is None:
        samples = _GRID
        if s_poles is not None and s_poles.size:
            # resolve the fastest oscillation with 20 points per period
            wmax = float(np.max(np.abs(s_poles.imag)))
            if wmax > 0:
                samples = max(samples, int(horizon * wmax / (2 * math.pi) * 20))
        samples = min(samples, _MAX_SAMPLES)
        step = horizon / samples
    else:
        step = h
        samples = min(math.ceil(horizon / h), _MAX_SAMPLES)
    t = np.arange(samples + 1) * step
    return t, float(t[-1]), step


def _open_loop_step(plant: Plant) -> tuple[StepInfo | None, str | None]:
    poles = plant.poles()
    if poles.size and np.max(poles.real) >= 0:
        worst = poles[np.argmax(poles.real)]
        if abs(worst) < 1e-12:
            return None, "the plant integrates (pole at s = 0): its step response grows without bound"
        return None, f"the plant is unstable (pole at s = {_complex(worst)}): its step response grows without bound"
    decay = -float(np.max(poles.real)) if poles.size else math.inf
    t, _, _ = _grid(decay, poles, None, plant)
    y = plant.step_response(t)[0]
    final = float(plant.dc_gain()[0, 0])
    if final == 0:
        return None, "the plant's static gain is zero, so step metrics relative to the final value are undefined"
    return step_info(t, y, final_value=final), None


def _complex(value: complex) -> str:
    if abs(value.imag) < 1e-12:
        return f"{value.real:.6g}"
    return f"{value.real:.6g} {'+' if value.imag >= 0 else '-'} {abs(value.imag):.6g}j"
