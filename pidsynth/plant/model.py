"""Nonlinear plant models from equations: ``dx/dt = f(x, u, p)``, ``y = h(x, u, p)``, trimmed and linearized.

A :class:`NonlinearModel` is built from equation texts (parsed by
:mod:`pidsynth.plant.equations`, never evaluated as Python) into CasADi
functions ``f(x, u, p)`` and ``h(x, u, p)``:

* states ``x`` and inputs ``u`` are in their *declared* units (``cm``, ``V``),
  ``f`` in state units per second, ``h`` in the outputs' declared units;
* parameters ``p`` are in SI, and the equations are evaluated in SI inside
  (each name stands for its value times its unit's SI factor), so a model
  may mix ``cm``, ``cm^2`` and ``cm/s^2`` freely;
* the units are checked: every right-hand side must be in the state's unit
  per second, every output expression in the output's unit.

:meth:`NonlinearModel.trim` finds an equilibrium ``f(x0, u0) = 0`` for given
inputs, or for given outputs with the inputs solved for (the square system
``f(x, u) = 0, h(x, u) = y*``), by a damped Newton method on CasADi's exact
Jacobian with IPOPT as the fallback. :meth:`NonlinearModel.linearize`
returns the :class:`~pidsynth.plant.lti.Plant` of the exact Jacobians at that
point, in deviation variables: its input is ``u - u0``, its output
``y - y0``, its state ``x - x0``.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from pidsynth.errors import ExpressionError, ModelError, did_you_mean
from pidsynth.plant.equations import (
    DIMENSIONLESS,
    RESERVED_NAMES,
    Symbol,
    Unit,
    parse_equation,
    parse_unit,
    parse_value,
)
from pidsynth.plant.lti import Plant

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

__all__ = ["InputDefinition", "NonlinearModel", "OperatingPoint", "OutputDefinition", "StateDefinition"]

_NAME = re.compile(r"[A-Za-z_][A-Za-z_0-9]*\Z")
_SECOND = parse_unit("s")
_NEWTON_ITERATIONS = 60
_ACCEPT = 1e-8  # residual accepted, relative to 1 + the residual at the guesses
_SINGULAR = 1e-10  # smallest/largest singular value of the equilibrated Jacobian
Value = float | str  # a number in the signal's unit, or a string with its own unit


@dataclass(frozen=True)
class StateDefinition:
    """A state: its name, unit, guess for the trim and optional plausible range (bounds of the trim search)."""

    name: str
    unit: str = ""
    guess: Value = 0.0
    limits: tuple[Value, Value] | None = None


@dataclass(frozen=True)
class InputDefinition:
    """An input: its name, unit, actuator range and optional guess (for inputs the trim solves for)."""

    name: str
    unit: str = ""
    limits: tuple[Value, Value] | None = None
    guess: Value | None = None


@dataclass(frozen=True)
class OutputDefinition:
    """An output: its name, its expression in states and inputs, and its unit (None: see the model)."""

    name: str
    expression: str
    unit: str | None = None


@dataclass(frozen=True)
class OperatingPoint:
    """An equilibrium of a :class:`NonlinearModel`, in the model's declared units.

    Attributes
    ----------
    states, inputs, outputs
        ``x0``, ``u0`` and ``y0 = h(x0, u0)``.
    residual
        ``max |f(x0, u0)|`` (state units per second; plus the output mismatch when outputs were given).
    stable
        Whether every eigenvalue of ``df/dx`` has a negative real part.
    eigenvalues
        The eigenvalues of ``df/dx`` (1/s).
    notes
        Remarks for the report, e.g. that the equilibrium is unstable.
    method
        ``"newton"`` or ``"ipopt"``: which solver found it.
    """

    states: tuple[float, ...]
    inputs: tuple[float, ...]
    outputs: tuple[float, ...]
    residual: float
    stable: bool
    eigenvalues: tuple[complex, ...]
    notes: tuple[str, ...] = ()
    method: str = "newton"


def _fail(message: str, part: tuple[str | int, ...], exc: ExpressionError | None = None) -> ModelError:
    return ModelError(message, part=part, position=exc.position if exc is not None else None)


def _unit(text: str | None, part: tuple[str | int, ...]) -> Unit:
    try:
        return parse_unit(text or "")
    except ExpressionError as exc:
        raise _fail(exc.message, part, exc) from None


def _value(raw: Value, unit: Unit, part: tuple[str | int, ...]) -> float:
    """``raw`` in ``unit``: a bare number already is, a string with a unit is converted."""
    try:
        si, written = parse_value(raw, unit)
    except ExpressionError as exc:
        raise _fail(exc.message, part, exc) from None
    # a number already in the unit stays exactly as written (no round trip through SI)
    return si / unit.factor if written is not unit else float(raw)


def _limits(raw: tuple[Value, Value] | None, unit: Unit, part: tuple[str | int, ...]) -> tuple[float, float]:
    if raw is None:
        return (-math.inf, math.inf)
    if len(raw) != 2:
        raise ModelError(f"expected limits [low, high], found {len(raw)} values", part=part)
    low, high = (_value(v, unit, (*part, i)) if not _infinite(v) else float(v) for i, v in enumerate(raw))
    if not low < high:
        raise ModelError(f"expected limits [low, high] with low < high, found [{low:g}, {high:g}]", part=part)
    return (low, high)


def _infinite(value: Value) -> bool:
    return isinstance(value, float) and math.isinf(value)


def _show(values: Iterable[float], names: Sequence[str], units: Sequence[Unit]) -> str:
    return ", ".join(f"{n} = {v:.6g}{' ' + u.text if u.text else ''}" for n, v, u in zip(names, values, units))


def _delays(values: Sequence[float], count: int, what: str) -> tuple[float, ...]:
    if len(values) not in (0, 1, count):
        raise ModelError(f"expected one {what} delay or {count}, found {len(values)}", part=(f"{what}_delay",))
    return tuple(values) * (count if len(values) == 1 else 1)


@dataclass(frozen=True, eq=False)
class NonlinearModel:
    """A nonlinear state-space model ``dx/dt = f(x, u, p)``, ``y = h(x, u, p)`` with CasADi functions.

    Build one with :meth:`from_equations`. States and inputs are in their
    declared units, parameters in SI (see the module docstring).

    Attributes
    ----------
    name
        A label for reports.
    state_names, state_units, state_guesses, state_limits
        The states, their units, the guesses of the trim and their plausible ranges.
    input_names, input_units, input_limits, input_guesses
        The inputs, units, actuator ranges (``(-inf, inf)`` when none) and
        guesses for the trim (NaN: the middle of the range, else 0).
    output_names, output_units
        The outputs and their units.
    parameter_names, parameter_values, parameter_units
        The parameters, their values in SI and the units they were given in.
    equations, output_expressions
        The texts, one per state and one per output.
    f, h
        CasADi functions ``(x, u, p) -> dx/dt`` and ``(x, u, p) -> y``.
    jacobians
        CasADi function ``(x, u, p) -> (df/dx, df/du, dh/dx, dh/du)``.
    input_delay, output_delay
        Dead time per input / output in s, for the linearization.
    """

    name: str
    state_names: tuple[str, ...]
    state_units: tuple[Unit, ...]
    state_guesses: tuple[float, ...]
    state_limits: tuple[tuple[float, float], ...]
    input_names: tuple[str, ...]
    input_units: tuple[Unit, ...]
    input_limits: tuple[tuple[float, float], ...]
    input_guesses: tuple[float, ...]
    output_names: tuple[str, ...]
    output_units: tuple[Unit, ...]
    parameter_names: tuple[str, ...]
    parameter_values: tuple[float, ...]
    parameter_units: tuple[Unit, ...]
    equations: tuple[str, ...]
    output_expressions: tuple[str, ...]
    f: Any = field(repr=False)
    h: Any = field(repr=False)
    jacobians: Any = field(repr=False)
    input_delay: tuple[float, ...] = ()
    output_delay: tuple[float, ...] = ()

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_equations(
        cls,
        *,
        states: Sequence[StateDefinition],
        inputs: Sequence[InputDefinition],
        outputs: Sequence[OutputDefinition],
        equations: Mapping[str, str],
        parameters: Mapping[str, Value] | None = None,
        input_delay: Sequence[float] = (),
        output_delay: Sequence[float] = (),
        check_units: bool = True,
        name: str = "model",
    ) -> NonlinearModel:
        """Parse the equations and build the model.

        Parameters
        ----------
        states, inputs, outputs
            The signals (see :class:`StateDefinition` and friends).
        equations
            State name -> right-hand side, e.g. ``{"h1": "-a1/A1*sqrt(2*g*h1) + k1/A1*v1"}``.
        parameters
            Name -> value: a number (dimensionless) or a string with its unit (``"28 cm^2"``).
        input_delay, output_delay
            Dead time in s: none, one for all, or one per input / output.
        check_units
            Check the equations' dimensions (see :mod:`pidsynth.plant.equations`).
        name
            A label for reports.

        Raises
        ------
        ModelError
            With :attr:`~pidsynth.errors.ModelError.part` (and the character
            position inside a text) of the first problem: a bad name or unit,
            an equation that does not parse, a state without an equation or
            an equation for an unknown state, inconsistent units.
        """
        import casadi as ca

        parameters = dict(parameters or {})
        _check_names(parameters, states, inputs, outputs)
        p_units, p_values = [], []
        for key, raw in parameters.items():
            try:
                si, unit = parse_value(raw)
            except ExpressionError as exc:
                raise _fail(exc.message, ("parameters", key), exc) from None
            p_values.append(si)
            p_units.append(unit)
        x_units = [_unit(s.unit, ("states", s.name, "unit")) for s in states]
        u_units = [_unit(i.unit, ("inputs", i.name, "unit")) for i in inputs]
        x = ca.SX.sym("x", len(states))
        u = ca.SX.sym("u", len(inputs))
        p = ca.SX.sym("p", len(parameters))
        symbols: dict[str, Symbol] = {}
        for k, (key, unit) in enumerate(zip(parameters, p_units)):
            symbols[key] = Symbol(p[k], "parameter", unit.dimension)
        for i, (s, unit) in enumerate(zip(states, x_units)):
            symbols[s.name] = Symbol(x[i] * unit.factor, "state", unit.dimension)
        for j, (i_def, unit) in enumerate(zip(inputs, u_units)):
            symbols[i_def.name] = Symbol(u[j] * unit.factor, "input", unit.dimension)

        state_names = [s.name for s in states]
        for key in equations:
            if key not in state_names:
                hint = did_you_mean(key, state_names) or f" (the states are {', '.join(state_names)})"
                raise ModelError(f"equation for an unknown state {key!r}{hint}", part=("equations", key), at_key=True)
        rates = []
        for s, unit in zip(states, x_units):
            if s.name not in equations:
                raise ModelError(
                    f"state {s.name!r} has no equation; add equations.{s.name}: its time derivative",
                    part=("states", s.name),
                    at_key=True,
                )
            parsed = _parse(equations[s.name], symbols, check_units, ("equations", s.name))
            expected = unit.dimension / _SECOND.dimension
            # a dimensionless state may have a dimensionless rate: a model without units is not forced to have some
            plain = unit.dimension.is_dimensionless and parsed.dimension.is_dimensionless
            if check_units and parsed.dimension != expected and not plain:
                shown = f"{unit.text}/s" if unit.text else "1/s"
                raise ModelError(
                    f"the right-hand side is in {parsed.dimension}, but d{s.name}/dt is in {expected} ({shown}); "
                    "check the parameters' units (a number without a unit is dimensionless)",
                    part=("equations", s.name),
                    position=0,
                )
            rates.append(parsed.value / unit.factor)
        y_units, ys = [], []
        for o in outputs:
            parsed = _parse(o.expression, symbols, check_units, ("outputs", o.name, "expression"))
            unit = _output_unit(o, parsed.dimension, states, inputs, check_units)
            if check_units and parsed.dimension != unit.dimension:
                raise ModelError(
                    f"the expression is in {parsed.dimension}, but its unit {unit.text or '(none)'!r} is "
                    f"{unit.dimension}",
                    part=("outputs", o.name, "expression"),
                    position=0,
                )
            y_units.append(unit)
            ys.append(parsed.value / unit.factor)
        f_expr, h_expr = ca.vertcat(*rates), ca.vertcat(*ys)
        jacobians = [ca.jacobian(f_expr, x), ca.jacobian(f_expr, u), ca.jacobian(h_expr, x), ca.jacobian(h_expr, u)]
        x_guess = tuple(_value(s.guess, unit, ("states", s.name, "guess")) for s, unit in zip(states, x_units))
        u_guess = tuple(
            math.nan if i.guess is None else _value(i.guess, unit, ("inputs", i.name, "guess"))
            for i, unit in zip(inputs, u_units)
        )
        return cls(
            name=name,
            state_names=tuple(state_names),
            state_units=tuple(x_units),
            state_guesses=x_guess,
            state_limits=tuple(_limits(s.limits, u_, ("states", s.name, "limits")) for s, u_ in zip(states, x_units)),
            input_names=tuple(i.name for i in inputs),
            input_units=tuple(u_units),
            input_limits=tuple(_limits(i.limits, u_, ("inputs", i.name, "limits")) for i, u_ in zip(inputs, u_units)),
            input_guesses=u_guess,
            output_names=tuple(o.name for o in outputs),
            output_units=tuple(y_units),
            parameter_names=tuple(parameters),
            parameter_values=tuple(p_values),
            parameter_units=tuple(p_units),
            equations=tuple(equations[s] for s in state_names),
            output_expressions=tuple(o.expression for o in outputs),
            f=ca.Function("f", [x, u, p], [f_expr], ["x", "u", "p"], ["dxdt"]),
            h=ca.Function("h", [x, u, p], [h_expr], ["x", "u", "p"], ["y"]),
            jacobians=ca.Function("jacobians", [x, u, p], jacobians, ["x", "u", "p"], ["A", "B", "C", "D"]),
            input_delay=_delays(input_delay, len(inputs), "input"),
            output_delay=_delays(output_delay, len(outputs), "output"),
        )

    def with_parameters(self, **values: Value) -> NonlinearModel:
        """The same model with some parameters changed (a number in SI, or a string with a unit of the same dimension).

        The CasADi functions take the parameters as arguments, so nothing is parsed again.

        Raises
        ------
        ModelError
            For an unknown parameter or a value of another dimension.
        """
        new = list(self.parameter_values)
        for key, raw in values.items():
            if key not in self.parameter_names:
                hint = did_you_mean(key, self.parameter_names)
                raise ModelError(f"no parameter named {key!r}{hint}", part=("parameters", key), at_key=True)
            k = self.parameter_names.index(key)
            unit = self.parameter_units[k]
            si_unit = Unit(str(unit.dimension), 1.0, unit.dimension)
            if isinstance(raw, str):
                new[k] = _value(raw, si_unit, ("parameters", key))
            else:
                new[k] = float(raw)
        return replace(self, parameter_values=tuple(new))

    # ------------------------------------------------------------------ evaluation
    @property
    def nstates(self) -> int:
        """The number of states."""
        return len(self.state_names)

    @property
    def ninputs(self) -> int:
        """The number of inputs."""
        return len(self.input_names)

    @property
    def noutputs(self) -> int:
        """The number of outputs."""
        return len(self.output_names)

    def derivative(self, x: ArrayLike, u: ArrayLike) -> np.ndarray:
        """``f(x, u)`` at the model's parameters (state units per second)."""
        return np.asarray(self.f(x, u, self.parameter_values), dtype=float).ravel()

    def output(self, x: ArrayLike, u: ArrayLike) -> np.ndarray:
        """``h(x, u)`` at the model's parameters (the outputs' units)."""
        return np.asarray(self.h(x, u, self.parameter_values), dtype=float).ravel()

    # ------------------------------------------------------------------ trim
    def trim(
        self, inputs: Mapping[str, Value] | None = None, outputs: Mapping[str, Value] | None = None
    ) -> OperatingPoint:
        """An equilibrium ``f(x0, u0) = 0`` with the given inputs and/or outputs.

        Parameters
        ----------
        inputs, outputs
            Name -> value (a number in the signal's unit, or a string with a
            unit). As many values in total as the model has inputs: the inputs
            not given are solved for, so that the given outputs hold.

        Returns
        -------
        OperatingPoint
            The equilibrium, its residual and stability (with a note when unstable).

        Raises
        ------
        ModelError
            Located at ``operating_point``: a wrong number of values or an
            unknown name, no equilibrium found (with the residual), a singular
            Jacobian at the equilibrium, an input outside its limits.
        """
        import casadi as ca

        fixed = self._targets(inputs or {}, "inputs", self.input_names, self.input_units)
        targets = self._targets(outputs or {}, "outputs", self.output_names, self.output_units)
        if len(fixed) + len(targets) != self.ninputs:
            raise ModelError(
                f"expected {self.ninputs} operating-point value{'s' if self.ninputs != 1 else ''} in total "
                f"(inputs given plus outputs given, one per input), found {len(fixed)} + {len(targets)}",
                part=("operating_point",),
                at_key=True,
            )
        free = [j for j in range(self.ninputs) if j not in fixed]
        n = self.nstates
        z = ca.SX.sym("z", n + len(free))
        u = [z[n + free.index(j)] if j in free else fixed[j] for j in range(self.ninputs)]
        u_vec = ca.vertcat(*u) if u else ca.SX(0, 1)
        p = ca.DM(self.parameter_values) if self.parameter_values else ca.DM(0, 1)
        residual = [self.f(z[:n], u_vec, p)]
        if targets:
            y = self.h(z[:n], u_vec, p)
            residual.append(ca.vertcat(*(y[i] - value for i, value in targets.items())))
        g = ca.vertcat(*residual)
        system = ca.Function("trim", [z], [g, ca.jacobian(g, z)])
        guess = np.array([*self.state_guesses, *(self._input_guess(j) for j in free)])
        bounds = [*self.state_limits, *((-math.inf, math.inf) for _ in free)]
        found, method = _newton(system, guess)
        if found is None or not _inside(found[:n], self.state_limits):
            found, method = _ipopt(g, z, guess, bounds), "ipopt"
            if found is not None:
                polished, _ = _newton(system, found)
                found = polished if polished is not None and _inside(polished[:n], self.state_limits) else found
        best = found if found is not None else guess
        values, jacobian = (np.asarray(v, dtype=float) for v in system(best))
        values = values.ravel()
        scale = 1.0 + float(np.max(np.abs(np.asarray(system(guess)[0], dtype=float)), initial=0.0))
        if found is None or not np.all(np.isfinite(values)) or np.max(np.abs(values), initial=0.0) > _ACCEPT * scale:
            raise ModelError(self._no_equilibrium(best, values), part=("operating_point",), at_key=True)
        self._check_singular(jacobian, best)
        x0 = best[:n]
        u0 = np.array([best[n + free.index(j)] if j in free else fixed[j] for j in range(self.ninputs)])
        self._check_limits(x0, u0)
        return self._point(x0, u0, float(np.max(np.abs(values), initial=0.0)), method)

    def _targets(
        self, given: Mapping[str, Value], what: str, names: tuple[str, ...], units: tuple[Unit, ...]
    ) -> dict[int, float]:
        out: dict[int, float] = {}
        for key, raw in given.items():
            if key not in names:
                hint = did_you_mean(key, names) or f"; the {what} are {', '.join(names)}"
                raise ModelError(
                    f"no {what[:-1]} named {key!r}{hint}", part=("operating_point", what, key), at_key=True
                )
            index = names.index(key)
            out[index] = _value(raw, units[index], ("operating_point", what, key))
        return out

    def _input_guess(self, j: int) -> float:
        if not math.isnan(self.input_guesses[j]):
            return self.input_guesses[j]
        low, high = self.input_limits[j]
        if math.isfinite(low) and math.isfinite(high):
            return 0.5 * (low + high)
        return low if math.isfinite(low) else (high if math.isfinite(high) else 0.0)

    def _no_equilibrium(self, z: np.ndarray, values: np.ndarray) -> str:
        n = self.nstates
        x = _show(z[:n], self.state_names, self.state_units)
        if not np.all(np.isfinite(values)):
            return (
                f"no equilibrium found: the equations are not finite near the guesses ({x}); "
                "give guesses inside the equations' domain (e.g. a positive level under a square root)"
            )
        k = int(np.argmax(np.abs(values)))
        where = f"dx/dt of {self.state_names[k]}" if k < n else "the given outputs"
        return (
            f"no equilibrium found: the residual is {np.max(np.abs(values)):.3g} (in {where}) at {x}; "
            "try better guesses (states.<name>.guess) or check the equations and the operating point"
        )

    def _check_singular(self, jacobian: np.ndarray, z: np.ndarray) -> None:
        # equilibrate rows and columns first: units alone must not make a matrix look singular
        rows = np.linalg.norm(jacobian, axis=1)
        cols = np.linalg.norm(jacobian, axis=0)
        if np.any(rows == 0) or np.any(cols == 0):
            ratio = 0.0
        else:
            sigma = np.linalg.svd(jacobian / rows[:, None] / cols[None, :], compute_uv=False)
            ratio = float(sigma[-1] / sigma[0])
        if ratio < _SINGULAR:
            x = _show(z[: self.nstates], self.state_names, self.state_units)
            raise ModelError(
                f"the Jacobian of the trim equations is singular at the equilibrium ({x}): it is not isolated "
                "(an integrating state, or an input that reaches no state?); give outputs instead of inputs in "
                "operating_point, or check the equations",
                part=("operating_point",),
                at_key=True,
            )

    def _check_limits(self, x0: np.ndarray, u0: np.ndarray) -> None:
        for values, names, units, limits, what in (
            (u0, self.input_names, self.input_units, self.input_limits, "input"),
            (x0, self.state_names, self.state_units, self.state_limits, "state"),
        ):
            for value, name, unit, (low, high) in zip(values, names, units, limits):
                slack = 1e-9 * (1.0 + max(abs(v) for v in (low, high, value) if math.isfinite(v)))
                if value < low - slack or value > high + slack:
                    label = f" {unit.text}" if unit.text else ""
                    raise ModelError(
                        f"the operating point needs {what} {name} = {value:.6g}{label}, outside its limits "
                        f"[{low:g}, {high:g}]{label}; choose another operating point",
                        part=("operating_point",),
                        at_key=True,
                    )

    def _point(self, x0: np.ndarray, u0: np.ndarray, residual: float, method: str) -> OperatingPoint:
        a = np.asarray(self.jacobians(x0, u0, self.parameter_values)[0], dtype=float)
        eigenvalues = np.linalg.eigvals(a) if a.size else np.zeros(0)
        tolerance = 1e-9 * max(1.0, float(np.max(np.abs(eigenvalues), initial=0.0)))
        notes = []
        worst = float(np.max(eigenvalues.real, initial=-math.inf))
        if worst > tolerance:
            notes.append(
                f"the equilibrium is unstable (eigenvalue {worst:.4g} 1/s of df/dx): the loops must stabilize it"
            )
        elif worst > -tolerance:
            notes.append("the equilibrium is marginally stable (an eigenvalue of df/dx at 0: an integrating state)")
        return OperatingPoint(
            states=tuple(float(v) for v in x0),
            inputs=tuple(float(v) for v in u0),
            outputs=tuple(float(v) for v in self.output(x0, u0)),
            residual=residual,
            stable=worst < -tolerance,
            eigenvalues=tuple(complex(v) for v in eigenvalues),
            notes=tuple(notes),
            method=method,
        )

    # ------------------------------------------------------------------ linearization
    @property
    def is_linear(self) -> bool:
        """True when the equations are affine in the states and inputs and nothing limits them.

        Then the linearization at any operating point is the model itself (no limits to hit),
        and a nonlinear simulation would only repeat the linear verification.
        """
        import casadi as ca

        limited = any(math.isfinite(v) for pair in (*self.state_limits, *self.input_limits) for v in pair)
        if limited:
            return False
        x = ca.SX.sym("x", self.nstates)
        u = ca.SX.sym("u", len(self.input_names))
        matrices = self.jacobians(x, u, self.parameter_values)
        stacked = ca.vertcat(*(ca.vec(m) for m in matrices))
        return not bool(ca.depends_on(stacked, ca.vertcat(x, u)))

    def linearize(self, point: OperatingPoint) -> Plant:
        """The linearization at ``point``: ``A = df/dx``, ``B = df/du``, ``C = dh/dx``, ``D = dh/du`` (exact).

        The plant is in deviation variables (input ``u - u0``, output
        ``y - y0``, state ``x - x0``), in the declared units, with the
        model's names, units and delays.
        """
        a, b, c, d = (
            np.asarray(m, dtype=float) for m in self.jacobians(point.states, point.inputs, self.parameter_values)
        )
        return Plant(
            a.reshape(self.nstates, self.nstates),
            b.reshape(self.nstates, self.ninputs),
            c.reshape(self.noutputs, self.nstates),
            d.reshape(self.noutputs, self.ninputs),
            input_delay=self.input_delay,
            output_delay=self.output_delay,
            input_names=self.input_names,
            output_names=self.output_names,
            input_units=tuple(u.text for u in self.input_units),
            output_units=tuple(u.text for u in self.output_units),
            name=self.name,
        )


# ---------------------------------------------------------------------- helpers
def _check_names(
    parameters: Mapping[str, Value],
    states: Sequence[StateDefinition],
    inputs: Sequence[InputDefinition],
    outputs: Sequence[OutputDefinition],
) -> None:
    seen: dict[str, str] = {}
    groups: list[tuple[str, Sequence[str]]] = [
        ("parameters", list(parameters)),
        ("states", [s.name for s in states]),
        ("inputs", [i.name for i in inputs]),
    ]
    for group, names in groups:
        for key in names:
            part: tuple[str | int, ...] = (group, key)
            if not isinstance(key, str) or not _NAME.match(key):
                raise ModelError(
                    f"{key!r} is not a valid name: use letters, digits and '_', starting with a letter",
                    part=part,
                    at_key=True,
                )
            if key in RESERVED_NAMES:
                raise ModelError(
                    f"{key!r} is a function or constant of the equations; rename it", part=part, at_key=True
                )
            if key in seen:
                raise ModelError(
                    f"{key!r} is both one of the {seen[key]} and one of the {group}", part=part, at_key=True
                )
            seen[key] = group
    for what, items in (("state", states), ("input", inputs), ("output", outputs)):
        if not items:
            raise ModelError(f"the model needs at least one {what}", part=(f"{what}s",))
    names = [o.name for o in outputs]
    for o in outputs:
        if names.count(o.name) > 1:
            raise ModelError(f"output {o.name!r} is defined twice", part=("outputs", o.name), at_key=True)


def _parse(text: str, symbols: Mapping[str, Symbol], check_units: bool, part: tuple[str | int, ...]) -> Any:
    try:
        return parse_equation(text, symbols, check_units=check_units)
    except ExpressionError as exc:
        raise _fail(exc.message, part, exc) from None


def _output_unit(
    output: OutputDefinition,
    dimension: Any,
    states: Sequence[StateDefinition],
    inputs: Sequence[InputDefinition],
    check_units: bool,
) -> Unit:
    """The unit of an output: as given, else the unit of the single signal it is, else SI of its dimension."""
    if output.unit is not None:
        return _unit(output.unit, ("outputs", output.name, "unit"))
    bare = output.expression.strip()
    for name, unit in [(s.name, s.unit) for s in states] + [(i.name, i.unit) for i in inputs]:
        if name == bare:
            return _unit(unit, ("outputs", output.name, "unit"))
    if not check_units or dimension == DIMENSIONLESS:
        return Unit("", 1.0, DIMENSIONLESS)
    return Unit(str(dimension), 1.0, dimension)


def _inside(x: np.ndarray, limits: Sequence[tuple[float, float]]) -> bool:
    return all(low <= v <= high for v, (low, high) in zip(x, limits))


def _newton(system: Any, start: np.ndarray) -> tuple[np.ndarray | None, str]:
    """A damped Newton method on ``system(z) -> (g, dg/dz)``: the root, or None when it stalls.

    The step is halved until the residual norm decreases and stays finite,
    so a step into a square root of a negative level is cut back, not taken.
    """
    z = np.array(start, dtype=float)
    g, jac = (np.asarray(v, dtype=float) for v in system(z))
    g = g.ravel()
    if not np.all(np.isfinite(g)) or not np.all(np.isfinite(jac)):
        return None, "newton"
    norm = float(np.linalg.norm(g))
    for _ in range(_NEWTON_ITERATIONS):
        if norm == 0.0:
            return z, "newton"
        try:
            step = np.linalg.solve(jac, -g)
        except np.linalg.LinAlgError:
            return None, "newton"
        t = 1.0
        while t > 1e-6:
            trial = z + t * step
            g_new, jac_new = (np.asarray(v, dtype=float) for v in system(trial))
            g_new = g_new.ravel()
            new_norm = float(np.linalg.norm(g_new))
            if np.all(np.isfinite(g_new)) and np.all(np.isfinite(jac_new)) and new_norm < (1 - 1e-4 * t) * norm:
                break
            t *= 0.5
        else:
            # no decrease: at a root to rounding (success) or stuck at a minimum of |g| (failure)
            return (z if np.max(np.abs(step)) <= 1e-10 * (1.0 + np.max(np.abs(z))) else None), "newton"
        z, g, jac, norm = trial, g_new, jac_new, new_norm
        if np.max(np.abs(t * step)) <= 1e-14 * (1.0 + np.max(np.abs(z))):
            return z, "newton"
    return z, "newton"


def _ipopt(g: Any, z: Any, guess: np.ndarray, bounds: Sequence[tuple[float, float]]) -> np.ndarray | None:
    """The root of ``g(z) = 0`` nearest the guess (scaled), by IPOPT within the states' limits; None if none."""
    import casadi as ca

    scale = np.maximum(np.abs(guess), 1.0)
    objective = 0.5 * ca.sumsqr((z - ca.DM(guess)) / ca.DM(scale))
    options: dict[str, Any] = {
        "ipopt": {"print_level": 0, "sb": "yes", "max_iter": 500, "tol": 1e-12, "acceptable_iter": 0},
        "print_time": False,
        "error_on_fail": False,
        "show_eval_warnings": False,  # a guess at a square root's zero is cut back, not worth a warning
    }
    solver = ca.nlpsol("trim", "ipopt", {"x": z, "f": objective, "g": g}, options)
    start = np.clip(guess, [b[0] for b in bounds], [b[1] for b in bounds])
    result = solver(x0=start, lbx=[b[0] for b in bounds], ubx=[b[1] for b in bounds], lbg=0.0, ubg=0.0)
    if not solver.stats().get("success", False):
        return None
    solution = np.asarray(result["x"], dtype=float).ravel()
    return solution if np.all(np.isfinite(solution)) else None
