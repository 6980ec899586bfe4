"""Parse model equations such as ``"-a1/A1*sqrt(2*g*h1) + k1/A1*v1"`` into CasADi expressions, and units.

The grammar of an equation (a right-hand side, an output expression) is

* numbers (``2``, ``0.5``, ``1e-3``), names of parameters, states and inputs,
  and the constant ``pi``;
* ``+ - * /``, unary minus, powers ``^`` or ``**`` (right-associative,
  ``-x^2`` is ``-(x^2)``), parentheses;
* the functions ``sqrt, exp, log, sin, cos, tanh, abs`` of one argument and
  ``min, max`` of two.

The text goes through the project's own tokenizer and recursive descent
(like :mod:`pidsynth.plant.expression`); nothing is ever evaluated as Python.
Every name becomes the CasADi ``SX`` expression it stands for, so the result
is an exact symbolic expression that CasADi differentiates.

Units are checked while parsing. Each symbol carries a :class:`Dimension`
(exponents of m, kg, s, A, K, mol, cd); a sum needs terms of one dimension,
``sqrt`` halves the exponents, ``exp``, ``log`` and the trigonometric
functions need a dimensionless argument, a power of a quantity with a unit
needs a number as its exponent. Numbers written in an equation are
dimensionless. :func:`parse_unit` reads unit expressions such as ``cm^2``,
``cm^3/(V*s)`` or ``kg*m2`` (SI prefixes p n u µ m c d h k M G on the SI
units), and :func:`parse_value` a value with its unit (``"28 cm^2"``).

Limits keep hostile input bounded: the length of a text, the nesting depth,
the digits and decimal exponent of a number literal. Every error is an
:class:`~pidsynth.errors.ExpressionError` at the offending character.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from fractions import Fraction
from typing import Any, Literal

from pidsynth.errors import ExpressionError, did_you_mean

__all__ = [
    "DIMENSIONLESS", "FUNCTIONS", "RESERVED_NAMES", "Dimension", "ParsedExpression", "Symbol", "Unit",
    "parse_equation", "parse_unit", "parse_value"
]  # fmt: skip

_MAX_LENGTH = 10_000  # characters of one equation or unit
_MAX_DEPTH = 100  # nested parentheses, signs, powers and calls
_MAX_DIGITS = 64  # significant digits of one number literal
_MAX_DECIMAL_EXPONENT = 400  # |e| in a literal such as 1e-400
_MAX_LISTED = 12  # names listed per kind in an "undefined symbol" message

_NUMBER = re.compile(r"(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")
_INTEGER = re.compile(r"\d+")
_IDENT = re.compile(r"[A-Za-z_][A-Za-z_0-9]*")
# unit symbols: letters (µ, Ω included), % and °; digits right after a symbol are its exponent (m2)
_UNIT_WORD = re.compile(r"[A-Za-zµμΩ%°]+")
# Unicode minus and multiplication signs arrive when equations are pasted from documents.
_ALIASES = {"\u2212": "-", "\u00d7": "*", "\u00b7": "*", "\u22c5": "*"}

#: The functions of the equation grammar and their number of arguments.
FUNCTIONS: dict[str, int] = dict.fromkeys(("sqrt", "exp", "log", "sin", "cos", "tanh", "abs"), 1) | {"min": 2, "max": 2}
#: Names a model cannot give to a parameter, state or input.
RESERVED_NAMES = frozenset({*FUNCTIONS, "pi"})


# ---------------------------------------------------------------------- dimensions and units
_BASE = ("kg", "m", "s", "A", "K", "mol", "cd")  # in the order a unit is usually written


@dataclass(frozen=True)
class Dimension:
    """The exponents of the SI base units kg, m, s, A, K, mol and cd (radians are dimensionless)."""

    exponents: tuple[Fraction, ...] = (Fraction(0),) * len(_BASE)

    @classmethod
    def of(cls, **powers: int) -> Dimension:
        """``Dimension.of(m=1, s=-1)`` is a velocity."""
        return cls(tuple(Fraction(powers.get(base, 0)) for base in _BASE))

    def __mul__(self, other: Dimension) -> Dimension:
        return Dimension(tuple(a + b for a, b in zip(self.exponents, other.exponents)))

    def __truediv__(self, other: Dimension) -> Dimension:
        return Dimension(tuple(a - b for a, b in zip(self.exponents, other.exponents)))

    def __pow__(self, power: Fraction | int) -> Dimension:
        return Dimension(tuple(a * power for a in self.exponents))

    @property
    def is_dimensionless(self) -> bool:
        """Whether every exponent is zero."""
        return not any(self.exponents)

    def __str__(self) -> str:
        """The dimension in SI base units: ``m^3/(A*s^3)``, ``1`` for none."""
        up = [_power(base, e) for base, e in zip(_BASE, self.exponents) if e > 0]
        down = [_power(base, -e) for base, e in zip(_BASE, self.exponents) if e < 0]
        top = "*".join(up) or "1"
        if not down:
            return top
        return f"{top}/{down[0]}" if len(down) == 1 else f"{top}/({'*'.join(down)})"


def _power(base: str, exponent: Fraction) -> str:
    if exponent == 1:
        return base
    if exponent.denominator == 1:
        return f"{base}^{exponent.numerator}"
    return f"{base}^({exponent})"


DIMENSIONLESS = Dimension()


@dataclass(frozen=True)
class Unit:
    """A unit as written (``"cm^3/(V*s)"``), its SI value and its dimension."""

    text: str
    factor: float
    dimension: Dimension


_L, _M, _T, _I = Dimension.of(m=1), Dimension.of(kg=1), Dimension.of(s=1), Dimension.of(A=1)
_FORCE = Dimension.of(kg=1, m=1, s=-2)
_ENERGY = Dimension.of(kg=1, m=2, s=-2)
_POWER = Dimension.of(kg=1, m=2, s=-3)
# symbol -> (SI value, dimension, whether SI prefixes apply)
_SYMBOLS: dict[str, tuple[float, Dimension, bool]] = {
    "m": (1.0, _L, True),
    "g": (1e-3, _M, True),
    "s": (1.0, _T, True),
    "A": (1.0, _I, True),
    "K": (1.0, Dimension.of(K=1), True),
    "mol": (1.0, Dimension.of(mol=1), True),
    "cd": (1.0, Dimension.of(cd=1), False),
    "rad": (1.0, DIMENSIONLESS, True),
    "deg": (math.pi / 180, DIMENSIONLESS, False),
    "°": (math.pi / 180, DIMENSIONLESS, False),
    "min": (60.0, _T, False),
    "h": (3600.0, _T, False),
    "Hz": (1.0, Dimension.of(s=-1), True),  # cycles per second: 2*pi*f is the angular frequency
    "N": (1.0, _FORCE, True),
    "Pa": (1.0, _FORCE / _L**2, True),
    "bar": (1e5, _FORCE / _L**2, True),
    "J": (1.0, _ENERGY, True),
    "W": (1.0, _POWER, True),
    "V": (1.0, _POWER / _I, True),
    "C": (1.0, _I * _T, True),
    "ohm": (1.0, _POWER / _I**2, True),
    "Ω": (1.0, _POWER / _I**2, True),
    "F": (1.0, _I**2 * _T**4 / (_M * _L**2), True),
    "H": (1.0, _ENERGY / _I**2, True),
    "T": (1.0, _M / (_T**2 * _I), True),
    "Wb": (1.0, _ENERGY / _I, True),
    "L": (1e-3, _L**3, True),
    "l": (1e-3, _L**3, True),
    "%": (1e-2, DIMENSIONLESS, False),
}
_PREFIXES = {"p": 1e-12, "n": 1e-9, "u": 1e-6, "µ": 1e-6, "μ": 1e-6, "m": 1e-3, "c": 1e-2, "d": 1e-1}
_PREFIXES |= {"h": 1e2, "k": 1e3, "M": 1e6, "G": 1e9}
_OFFSET_UNITS = {"degC", "°C", "degF", "°F", "C°"}


def _unit_symbol(word: str) -> tuple[float, Dimension] | None:
    """The SI value and dimension of one unit symbol, with or without a prefix (None if unknown)."""
    if word in _SYMBOLS:
        factor, dimension, _ = _SYMBOLS[word]
        return factor, dimension
    prefix, rest = word[:1], word[1:]
    if prefix in _PREFIXES and rest in _SYMBOLS and _SYMBOLS[rest][2]:
        factor, dimension, _ = _SYMBOLS[rest]
        return _PREFIXES[prefix] * factor, dimension
    return None


# ---------------------------------------------------------------------- tokens
@dataclass(frozen=True)
class _Token:
    kind: str  # "num", "ident", "op", "(", ")", ",", "end"
    text: str
    pos: int


def _tokenize(text: str, *, units: bool) -> list[_Token]:
    tokens: list[_Token] = []
    i = 0
    words = _UNIT_WORD if units else _IDENT
    while i < len(text):
        ch = _ALIASES.get(text[i], text[i])
        if ch.isspace():
            i += 1
            continue
        if ch.isdigit() or (not units and ch == "." and i + 1 < len(text) and text[i + 1].isdigit()):
            # in a unit a number is an integer exponent or the 1 of 1/s: 'm2' is m^2, not m times 2
            match = (_INTEGER if units else _NUMBER).match(text, i)
            number = match.group() if match else ch
            tokens.append(_Token("num", number, i))
            i += len(number)
            continue
        match = words.match(text, i)
        if match is not None:
            tokens.append(_Token("ident", match.group(), i))
            i += len(match.group())
            continue
        if text.startswith("**", i):
            tokens.append(_Token("op", "^", i))
            i += 2
            continue
        if ch in "+-*/^":
            tokens.append(_Token("op", ch, i))
        elif ch in "(),":
            tokens.append(_Token(ch, ch, i))
        else:
            raise ExpressionError(_unexpected(text[i], units=units), expression=text, position=i)
        i += 1
    tokens.append(_Token("end", "", len(text)))
    return tokens


def _unexpected(ch: str, *, units: bool) -> str:
    if units:
        return f"unexpected character {ch!r} in a unit; write units such as cm^2, cm^3/(V*s) or kg*m/s^2"
    hint = "; write only the right-hand side, without 'dx/dt ='" if ch == "=" else ""
    return (
        f"unexpected character {ch!r}; an equation uses numbers, names, + - * / ^, parentheses and "
        f"the functions {', '.join(FUNCTIONS)}{hint}"
    )


class _Cursor:
    """The token list being parsed, with the depth guard both grammars share."""

    def __init__(self, text: str, *, units: bool) -> None:
        self.text = text
        self.tokens = _tokenize(text, units=units)
        self.index = 0
        self.depth = 0

    @property
    def token(self) -> _Token:
        return self.tokens[self.index]

    @property
    def previous(self) -> _Token:
        return self.tokens[self.index - 1] if self.index else self.tokens[0]

    def advance(self) -> _Token:
        token = self.tokens[self.index]
        self.index += 1
        return token

    def at(self, kind: str, text: str | None = None) -> bool:
        return self.token.kind == kind and (text is None or self.token.text == text)

    def error(self, message: str, position: int) -> ExpressionError:
        return ExpressionError(message, expression=self.text, position=position)

    def enter(self) -> None:
        # every cycle of the recursive descent passes here: bound it before Python's stack is
        self.depth += 1
        if self.depth > _MAX_DEPTH:
            raise self.error(f"the text nests more than {_MAX_DEPTH} levels deep; simplify it", self.token.pos)

    def leave(self) -> None:
        self.depth -= 1


def _check_length(text: object, what: str) -> str:
    if not isinstance(text, str):
        raise ExpressionError(
            f"{what} must be a string, found {type(text).__name__}", expression=repr(text), position=0
        )
    if len(text) > _MAX_LENGTH:
        raise ExpressionError(
            f"{what} has {len(text)} characters, more than {_MAX_LENGTH}; split the model into simpler equations",
            expression=text[:60] + "...",
            position=0,
        )
    return text


def _literal(cursor: _Cursor, token: _Token) -> float:
    """The value of a number literal, refusing what a double cannot hold."""
    text = token.text.lower()
    mantissa, _, exponent = text.partition("e")
    if len(mantissa) > _MAX_DIGITS:
        raise cursor.error(
            f"the number has more than {_MAX_DIGITS} digits; write it with an exponent (e.g. 1.5e-3)", token.pos
        )
    if not mantissa.replace(".", "").strip("0"):
        return 0.0
    power = exponent.lstrip("+-").lstrip("0")
    if len(power) > 3 or (exponent and abs(int(exponent)) > _MAX_DECIMAL_EXPONENT):
        what = "underflows" if exponent.startswith("-") else "overflows"
        raise cursor.error(f"the number {token.text} {what} double precision", token.pos)
    number = float(token.text)
    if not math.isfinite(number):
        raise cursor.error(f"the number {token.text} overflows double precision", token.pos)
    if number == 0:
        raise cursor.error(f"the number {token.text} underflows double precision (it rounds to 0)", token.pos)
    return number


# ---------------------------------------------------------------------- units
class _UnitParser:
    """``unit := power (("*"|"/") power)*``, ``power := atom ("^" exponent | digits)?``,
    ``atom := symbol | "1" | "(" unit ")"``, ``exponent := ["-"] integer | "(" ["-"] integer ["/" integer] ")"``.
    """

    def __init__(self, text: str) -> None:
        self.cursor = _Cursor(text, units=True)

    def parse(self) -> tuple[float, Dimension]:
        factor, dimension = self.product()
        token = self.cursor.token
        if token.kind == ")":
            raise self.cursor.error("unmatched ')' in the unit", token.pos)
        if token.kind != "end":
            raise self.cursor.error(
                f"expected '*' or '/' before {token.text!r}; write products of units with '*', as in N*m", token.pos
            )
        return factor, dimension

    def product(self) -> tuple[float, Dimension]:
        factor, dimension = self.power()
        while self.cursor.at("op", "*") or self.cursor.at("op", "/"):
            op = self.cursor.advance()
            right, right_dimension = self.power()
            if op.text == "*":
                factor, dimension = factor * right, dimension * right_dimension
            else:
                factor, dimension = factor / right, dimension / right_dimension
        return factor, dimension

    def power(self) -> tuple[float, Dimension]:
        self.cursor.enter()
        try:
            factor, dimension, end = self.atom()
            token = self.cursor.token
            if token.kind == "num" and token.pos == end:  # m2, cm3: the exponent written without '^'
                self.cursor.advance()
                exponent = Fraction(int(token.text))
            elif self.cursor.at("op", "^"):
                self.cursor.advance()
                token = self.cursor.token
                exponent = self.exponent()
            else:
                return factor, dimension
            if abs(exponent) > 12:
                raise self.cursor.error(f"the exponent {exponent} is larger than 12; no unit needs it", token.pos)
            return factor ** float(exponent), dimension**exponent
        finally:
            self.cursor.leave()

    def exponent(self) -> Fraction:
        cursor = self.cursor
        opening = cursor.advance() if cursor.at("(") else None
        sign = -1 if cursor.at("op", "-") else 1
        if cursor.at("op", "-") or cursor.at("op", "+"):
            cursor.advance()
        value = self.integer()
        if opening is not None:
            if cursor.at("op", "/"):
                cursor.advance()
                denominator = self.integer()
                if denominator == 0:
                    raise cursor.error("division by zero in the exponent", cursor.previous.pos)
                value = value / denominator
            if not cursor.at(")"):
                raise cursor.error("unclosed '(' in the exponent: add the matching ')'", opening.pos)
            cursor.advance()
        return sign * value

    def integer(self) -> Fraction:
        token = self.cursor.token
        if token.kind != "num":
            raise self.cursor.error("expected an integer exponent, as in m^2 or s^-1", token.pos)
        self.cursor.advance()
        if len(token.text) > 3:
            raise self.cursor.error(f"the exponent {token.text} is larger than 12; no unit needs it", token.pos)
        return Fraction(int(token.text))

    def atom(self) -> tuple[float, Dimension, int]:
        cursor = self.cursor
        token = cursor.token
        if token.kind == "ident":
            cursor.advance()
            found = _unit_symbol(token.text)
            if found is None:
                raise cursor.error(_unknown_unit(token.text), token.pos)
            return found[0], found[1], token.pos + len(token.text)
        if token.kind == "num" and token.text == "1":
            cursor.advance()
            return 1.0, DIMENSIONLESS, -1
        if token.kind == "(":
            cursor.advance()
            factor, dimension = self.product()
            if not cursor.at(")"):
                raise cursor.error("unclosed '(' in the unit: add the matching ')'", token.pos)
            cursor.advance()
            return factor, dimension, -1
        if token.kind == "end":
            raise cursor.error(f"the unit ends after {cursor.previous.text!r}; expected a unit symbol", token.pos)
        raise cursor.error(f"expected a unit symbol such as m, s, kg or V, found {token.text!r}", token.pos)


def _unknown_unit(word: str) -> str:
    if word in _OFFSET_UNITS:
        return f"unknown unit {word!r}: temperatures are in K (a unit with an offset is no factor of an SI unit)"
    known = [*_SYMBOLS, *(p + s for s, (_, _, prefixed) in _SYMBOLS.items() if prefixed for p in ("m", "c", "k", "u"))]
    hint = did_you_mean(word, known)
    return f"unknown unit {word!r}{hint or '; units are SI symbols (m, kg, s, A, K, mol, V, N, Pa, ...) with prefixes'}"


def parse_unit(text: str) -> Unit:
    """A unit expression: ``"cm^2"``, ``"cm^3/(V*s)"``, ``"kg*m2"``, ``"1/s"``, ``"%"``, ``""`` (none).

    Raises
    ------
    ExpressionError
        At the unknown symbol or the malformed part.

    Examples
    --------
    >>> unit = parse_unit("cm^3/(V*s)")
    >>> round(unit.factor, 12), str(unit.dimension)
    (1e-06, 'm*s^2*A/kg')
    """
    text = _check_length(text, "a unit")
    if not text.strip():
        return Unit("", 1.0, DIMENSIONLESS)
    factor, dimension = _UnitParser(text).parse()
    return Unit(text.strip(), factor, dimension)


_VALUE = re.compile(r"\s*[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")


def parse_value(value: float | int | str, unit: Unit | None = None) -> tuple[float, Unit]:
    """A value with its unit, in SI: ``"28 cm^2"`` -> ``(0.0028, Unit("cm^2", ...))``.

    A bare number is in ``unit`` when one is given (the unit of the signal it
    belongs to) and dimensionless otherwise. With ``unit``, a written unit must
    have its dimension.

    Raises
    ------
    ExpressionError
        For a malformed number or unit, or a unit of another dimension than ``unit``'s.
    """
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        raise ExpressionError(
            f"expected a number or a value with a unit such as '28 cm^2', found {type(value).__name__}",
            expression=repr(value),
            position=0,
        )
    if not isinstance(value, str):
        number = float(value)
        given = unit if unit is not None else Unit("", 1.0, DIMENSIONLESS)
        if not math.isfinite(number):
            raise ExpressionError("expected a finite number", expression=repr(value), position=0)
        return number * given.factor, given
    text = _check_length(value, "a value")
    match = _VALUE.match(text)
    if match is None:
        start = len(text) - len(text.lstrip())
        raise ExpressionError(
            "expected a number, optionally followed by a unit, as in '28 cm^2'", expression=text, position=start
        )
    number = float(match.group())
    if not math.isfinite(number):
        raise ExpressionError("the number overflows double precision", expression=text, position=0)
    rest = text[match.end() :]
    if not rest.strip():
        given = unit if unit is not None else Unit("", 1.0, DIMENSIONLESS)
        return number * given.factor, given
    try:
        written = parse_unit(rest)
    except ExpressionError as exc:
        raise ExpressionError(exc.message, expression=text, position=match.end() + exc.position) from None
    if unit is not None and written.dimension != unit.dimension:
        raise ExpressionError(
            f"the unit {written.text!r} ({written.dimension}) does not match {unit.text or 'a number'!r} "
            f"({unit.dimension})",
            expression=text,
            position=match.end() + len(rest) - len(rest.lstrip()),
        )
    return number * written.factor, written


# ---------------------------------------------------------------------- equations
SymbolKind = Literal["parameter", "state", "input"]


@dataclass(frozen=True)
class Symbol:
    """What a name in an equation stands for.

    Attributes
    ----------
    value
        The CasADi ``SX`` expression (in SI) that replaces the name.
    kind
        ``"parameter"``, ``"state"`` or ``"input"`` (for messages).
    dimension
        Its dimension, for the unit checks.
    """

    value: Any
    kind: SymbolKind
    dimension: Dimension = DIMENSIONLESS


@dataclass(frozen=True)
class ParsedExpression:
    """A parsed equation: the CasADi ``SX`` expression, its dimension and the names it uses."""

    value: Any
    dimension: Dimension
    names: frozenset[str]


@dataclass(frozen=True)
class _Term:
    value: Any  # an SX expression, or a float for a constant
    dimension: Dimension
    constant: bool
    pos: int


def _safe(function: Callable[..., float], *arguments: float) -> float:
    """A constant folded with ``function``; NaN where it is undefined (refused by the caller)."""
    try:
        return float(function(*arguments))
    except (ValueError, OverflowError, ZeroDivisionError):
        return math.nan


# folding constants: the functions of one argument in double precision
_NUMERIC: dict[str, Callable[[float], float]] = {"sqrt": math.sqrt, "exp": math.exp, "log": math.log}
_NUMERIC |= {"sin": math.sin, "cos": math.cos, "tanh": math.tanh, "abs": math.fabs}


class _EquationParser:
    """Recursive descent over

    ``expr := term (("+"|"-") term)*``, ``term := factor (("*"|"/") factor)*``,
    ``factor := ("+"|"-") factor | power``, ``power := atom ("^" factor)?``,
    ``atom := number | name | function "(" expr ("," expr)* ")" | "(" expr ")"``.
    """

    def __init__(self, text: str, symbols: Mapping[str, Symbol], check_units: bool) -> None:
        import casadi as ca

        self.ca = ca
        self.cursor = _Cursor(text, units=False)
        self.symbols = symbols
        self.check_units = check_units
        self.names: set[str] = set()

    def error(self, message: str, position: int) -> ExpressionError:
        return self.cursor.error(message, position)

    def parse(self) -> _Term:
        cursor = self.cursor
        if cursor.at("end"):
            raise self.error("the equation is empty; write a right-hand side such as -h1/10 + v1", 0)
        term = self.expr()
        token = cursor.token
        if token.kind == ")":
            raise self.error("unmatched ')': there is no '(' to close", token.pos)
        if token.kind == ",":
            raise self.error("unexpected ',' outside the arguments of min(...) or max(...)", token.pos)
        if token.kind != "end":
            raise self.error(_missing_operator(token), token.pos)
        return term

    def expr(self) -> _Term:
        term = self.term()
        while self.cursor.at("op", "+") or self.cursor.at("op", "-"):
            op = self.cursor.advance()
            right = self.term()
            self.same_dimension(term, right, op, "add" if op.text == "+" else "subtract")
            if op.text == "+":
                term = self.combine(term, right, term.value + right.value, term.dimension)
            else:
                term = self.combine(term, right, term.value - right.value, term.dimension)
        return term

    def term(self) -> _Term:
        term = self.factor()
        while self.cursor.at("op", "*") or self.cursor.at("op", "/"):
            op = self.cursor.advance()
            right = self.factor()
            if op.text == "*":
                term = self.combine(term, right, term.value * right.value, term.dimension * right.dimension)
            else:
                if right.constant and right.value == 0:
                    raise self.error("division by zero", right.pos)
                term = self.combine(term, right, term.value / right.value, term.dimension / right.dimension)
        return term

    def factor(self) -> _Term:
        self.cursor.enter()
        try:
            if self.cursor.at("op", "+") or self.cursor.at("op", "-"):
                op = self.cursor.advance()
                operand = self.factor()
                value = operand.value if op.text == "+" else -operand.value
                return _Term(value, operand.dimension, operand.constant, op.pos)
            return self.power()
        finally:
            self.cursor.leave()

    def power(self) -> _Term:
        base = self.atom()
        if not self.cursor.at("op", "^"):
            return base
        op = self.cursor.advance()
        start = self.cursor.token.pos
        exponent = self.factor()
        if self.check_units and not exponent.dimension.is_dimensionless:
            raise self.error(f"an exponent must be dimensionless, this one is in {exponent.dimension}", start)
        if not exponent.constant:
            if self.check_units and not base.dimension.is_dimensionless:
                raise self.error(
                    f"the base is in {base.dimension}: a power of a quantity with a unit needs a number as exponent",
                    start,
                )
            return _Term(self.ca.power(base.value, exponent.value), DIMENSIONLESS, False, base.pos)
        power = Fraction(exponent.value).limit_denominator(1000)
        if base.constant:
            value = _safe(math.pow, base.value, exponent.value)
            if not math.isfinite(value):
                raise self.error(f"{base.value:g}^{exponent.value:g} is not a finite number", op.pos)
            return _Term(value, DIMENSIONLESS, True, base.pos)
        return _Term(self.ca.power(base.value, exponent.value), base.dimension**power, False, base.pos)

    def atom(self) -> _Term:
        cursor = self.cursor
        token = cursor.token
        if token.kind == "num":
            cursor.advance()
            return _Term(_literal(cursor, token), DIMENSIONLESS, True, token.pos)
        if token.kind == "ident":
            return self.name()
        if token.kind == "(":
            cursor.advance()
            inner = self.expr()
            self.close(token)
            return _Term(inner.value, inner.dimension, inner.constant, token.pos)
        if token.kind == "end":
            previous = cursor.previous
            raise self.error(
                f"the equation ends after {previous.text!r}; expected a number, a name or '('", previous.pos
            )
        if token.kind in (")", ","):
            previous = cursor.previous
            if previous.kind == "(" and token.kind == ")":
                raise self.error("empty parentheses '()'", previous.pos)
            raise self.error(
                f"expected a number, a name or '(' after {previous.text!r}, found {token.text!r}", token.pos
            )
        raise self.error(f"expected a number, a name or '(' here, found the operator {token.text!r}", token.pos)

    def close(self, opening: _Token) -> None:
        token = self.cursor.token
        if token.kind == ")":
            self.cursor.advance()
            return
        if token.kind == "end":
            raise self.error("unclosed '(': add the matching ')'", opening.pos)
        if token.kind == ",":
            raise self.error("unexpected ','; only min(a, b) and max(a, b) take two arguments", token.pos)
        raise self.error(_missing_operator(token), token.pos)

    def name(self) -> _Term:
        token = self.cursor.advance()
        word = token.text
        if word in FUNCTIONS:
            return self.call(token)
        if word == "pi":
            return _Term(math.pi, DIMENSIONLESS, True, token.pos)
        if word not in self.symbols:
            raise self.error(self.undefined(word), token.pos)
        if self.cursor.at("("):
            kind = self.symbols[word].kind
            raise self.error(
                f"{word!r} is a {kind}, not a function; write {word}*(...) for a product", self.cursor.token.pos
            )
        symbol = self.symbols[word]
        self.names.add(word)
        return _Term(symbol.value, symbol.dimension, False, token.pos)

    def undefined(self, word: str) -> str:
        if word.lower() in {"nan", "inf", "infinity"}:
            return f"{word!r} is not a finite number; an equation uses finite numbers"
        if self.cursor.at("("):
            hint = did_you_mean(word, list(FUNCTIONS))
            return f"unknown function {word!r}{hint}; the functions are {', '.join(FUNCTIONS)}"
        groups = []
        for kind, label in (("state", "states"), ("input", "inputs"), ("parameter", "parameters")):
            names = [name for name, symbol in self.symbols.items() if symbol.kind == kind]
            if names:
                shown = names[:_MAX_LISTED] + (["..."] if len(names) > _MAX_LISTED else [])
                groups.append(f"the {label} are {', '.join(shown)}")
        listed = f" ({'; '.join(groups)})" if groups else " (the model defines no names)"
        hint = did_you_mean(word, [*self.symbols, *FUNCTIONS])
        return f"undefined symbol {word!r}{listed}{hint}"

    def call(self, token: _Token) -> _Term:
        cursor = self.cursor
        word = token.text
        if not cursor.at("("):
            raise self.error(f"{word} is a function: write {word}(...)", cursor.token.pos)
        opening = cursor.advance()
        arguments = [self.expr()]
        while cursor.at(","):
            cursor.advance()
            arguments.append(self.expr())
        self.close(opening)
        if len(arguments) != FUNCTIONS[word]:
            wanted = FUNCTIONS[word]
            raise self.error(
                f"{word} takes {wanted} argument{'s' if wanted != 1 else ''}, found {len(arguments)}", token.pos
            )
        return self.apply(word, arguments, token.pos, opening.pos + 1)

    def apply(self, word: str, arguments: list[_Term], pos: int, inside: int) -> _Term:
        ca = self.ca
        first = arguments[0]
        if word in ("min", "max"):
            second = arguments[1]
            self.same_dimension(first, second, _Token("op", ",", pos), f"take the {word} of")
            function = ca.fmin if word == "min" else ca.fmax
            if first.constant and second.constant:
                value = min(first.value, second.value) if word == "min" else max(first.value, second.value)
                return _Term(value, first.dimension, True, pos)
            return _Term(function(first.value, second.value), first.dimension, False, pos)
        if word == "sqrt":
            dimension = first.dimension ** Fraction(1, 2)
        elif word == "abs":
            dimension = first.dimension
        else:
            if self.check_units and not first.dimension.is_dimensionless:
                raise self.error(
                    f"the argument of {word} must be dimensionless, this one is in {first.dimension}", inside
                )
            dimension = DIMENSIONLESS
        if first.constant:
            value = _safe(_NUMERIC[word], first.value)
            if not math.isfinite(value):
                raise self.error(f"{word}({first.value:g}) is not a finite number", pos)
            return _Term(value, dimension, True, pos)
        symbolic = {"sqrt": ca.sqrt, "exp": ca.exp, "log": ca.log, "sin": ca.sin, "cos": ca.cos, "tanh": ca.tanh}
        return _Term((ca.fabs if word == "abs" else symbolic[word])(first.value), dimension, False, pos)

    def combine(self, left: _Term, right: _Term, value: Any, dimension: Dimension) -> _Term:
        if left.constant and right.constant:
            number = float(value)
            if not math.isfinite(number):
                raise self.error("the constant is not a finite number (it overflows double precision)", right.pos)
            return _Term(number, dimension, True, left.pos)
        return _Term(value, dimension, False, left.pos)

    def same_dimension(self, left: _Term, right: _Term, op: _Token, verb: str) -> None:
        if self.check_units and left.dimension != right.dimension:
            raise self.error(
                f"cannot {verb} {left.dimension} and {right.dimension}: the terms have different units", op.pos
            )


def _missing_operator(token: _Token) -> str:
    return (
        f"expected an operator (+ - * / ^) before {token.text!r}; products need an explicit '*', "
        "as in 2*h1 or (a+b)*(c+d)"
    )


def parse_equation(text: str, symbols: Mapping[str, Symbol], *, check_units: bool = True) -> ParsedExpression:
    """Parse a right-hand side or an output expression into a CasADi ``SX`` expression.

    Parameters
    ----------
    text
        The equation, e.g. ``"-a1/A1*sqrt(2*g*h1) + gamma1*k1/A1*v1"``.
    symbols
        Every name the equation may use and what it stands for.
    check_units
        Check that sums, powers and function arguments are dimensionally
        consistent (numbers in the text are dimensionless).

    Returns
    -------
    ParsedExpression
        The expression (a constant becomes an ``SX`` constant), its dimension
        and the names it uses.

    Raises
    ------
    ExpressionError
        At the offending character: an undefined symbol (listing the defined
        ones), an unknown function or a wrong number of arguments, unbalanced
        parentheses, a missing operator, a number double precision cannot
        hold, a constant that is not finite (``log(0)``, ``1/0``), a
        dimensional inconsistency.

    Examples
    --------
    >>> import casadi as ca
    >>> x = ca.SX.sym("x")
    >>> parsed = parse_equation("-x/2 + 1", {"x": Symbol(x, "state")})
    >>> float(ca.substitute(parsed.value, x, 4.0))
    -1.0
    """
    import casadi as ca

    text = _check_length(text, "an equation")
    parser = _EquationParser(text, symbols, check_units)
    term = parser.parse()
    value = ca.SX(term.value) if term.constant else term.value
    return ParsedExpression(value, term.dimension, frozenset(parser.names))
