"""Parse plant expressions such as ``"2*exp(-0.2*s)/(s+1)"`` into a :class:`Plant`.

Two forms are accepted.

* A SISO Laplace-domain expression in ``s``: numbers (``2``, ``0.1``, ``1e-3``),
  ``s``, ``+ - * /``, unary minus, parentheses, powers ``^`` or ``**`` with
  non-negative integer exponents, and ``exp(...)`` of an argument that is affine
  in ``s`` with a non-positive slope (``exp(-0.2*s)`` is a dead time of 0.2 s,
  ``exp(1)`` is the number e). The value must be a proper rational function
  times a single dead time.
* A model triple: ``"fopdt:K=2,T=1,L=0.2"`` for ``K exp(-L s)/(T s + 1)`` and
  ``"sopdt:K=1,T1=2,T2=0.5,L=0.1"`` for ``K exp(-L s)/((T1 s + 1)(T2 s + 1))``.
  Keys may come in any order; times are in seconds unless a unit is given
  (``L=20 ms``).

The arithmetic is exact: decimal literals become :class:`fractions.Fraction`
values, so ``0.1*s + 0.2*s - 0.3*s`` is exactly zero and
``exp(-0.1*s)*exp(-0.2*s)`` is exactly a 0.3 s delay. Nothing is cancelled:
``s/s`` stays a first-order numerator over a first-order denominator, because
a user who writes a pole at the origin means it. Only the final coefficients are
rounded to floating point.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from pidsynth.errors import ExpressionError
from pidsynth.plant.lti import Plant, PlantLabels
from pidsynth.units import parse_quantity

__all__ = ["parse_plant"]

_MAX_EXPONENT = 64
# Limits that keep hostile or mistyped input from hanging the parser: a plant of
# higher order is not numerically usable anyway, and the exact rational arithmetic
# must not grow numbers without bound.
_MAX_LENGTH = 10_000  # characters of an expression
_MAX_DEPTH = 100  # nested parentheses, signs and powers
_MAX_DEGREE = 64  # of the numerator and of the denominator
_MAX_BITS = 20_000  # of each exact coefficient's numerator and denominator
_MAX_DIGITS = 64  # significant digits of one number literal
_MAX_DECIMAL_EXPONENT = 400  # |e| in a literal such as 1e-400

_NUMBER = re.compile(r"(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")
_IDENT = re.compile(r"[A-Za-z_][A-Za-z_0-9]*")
# Unicode minus and multiplication signs arrive when expressions are pasted from documents.
_ALIASES = {"\u2212": "-", "\u00d7": "*", "\u00b7": "*"}


# ---------------------------------------------------------------------- tokens
@dataclass(frozen=True)
class _Token:
    kind: str  # "num", "ident", "op", "(", ")", "end"
    text: str
    pos: int


def _tokenize(text: str) -> list[_Token]:
    tokens: list[_Token] = []
    i = 0
    while i < len(text):
        ch = _ALIASES.get(text[i], text[i])
        if ch.isspace():
            i += 1
            continue
        if ch.isdigit() or (ch == "." and i + 1 < len(text) and text[i + 1].isdigit()):
            match = _NUMBER.match(text, i)
            number = match.group() if match else ch
            tokens.append(_Token("num", number, i))
            i += len(number)
            continue
        if ch.isalpha() or ch == "_":
            match = _IDENT.match(text, i)
            word = match.group() if match else ch
            tokens.append(_Token("ident", word, i))
            i += len(word)
            continue
        if text.startswith("**", i):
            tokens.append(_Token("op", "^", i))
            i += 2
            continue
        if ch in "+-*/^":
            tokens.append(_Token("op", ch, i))
        elif ch in "()":
            tokens.append(_Token(ch, ch, i))
        else:
            raise ExpressionError(
                f"unexpected character {text[i]!r}; a plant expression uses numbers, s, "
                "+ - * / ^, parentheses and exp(-L*s)",
                expression=text,
                position=i,
            )
        i += 1
    tokens.append(_Token("end", "", len(text)))
    return tokens


# ---------------------------------------------------------------------- exact values
def _trim(poly: np.ndarray) -> np.ndarray:
    nonzero = np.flatnonzero(poly != 0)
    if nonzero.size == 0:
        return np.array([Fraction(0)], dtype=object)
    return poly[nonzero[0] :]


def _poly(*coefficients: Fraction) -> np.ndarray:
    return np.array(list(coefficients), dtype=object)


def _is_zero(poly: np.ndarray) -> bool:
    return poly.size == 1 and poly[0] == 0


@dataclass(frozen=True, eq=False)
class _Value:
    """``num(s)/den(s) * exp(-delay*s)`` with exact rational coefficients.

    ``origin`` is the position of the construct that last changed the delay, so
    a negative (non-causal) total delay can be reported where it arose.
    """

    num: np.ndarray
    den: np.ndarray
    delay: Fraction
    origin: int

    @property
    def is_zero(self) -> bool:
        return _is_zero(self.num)

    @property
    def is_constant(self) -> bool:
        return self.num.size == 1 and self.den.size == 1 and self.delay == 0

    def constant(self) -> Fraction:
        return self.num[0] / self.den[0]


def _constant(value: Fraction, pos: int) -> _Value:
    return _Value(_poly(value), _poly(Fraction(1)), Fraction(0), pos)


# ---------------------------------------------------------------------- parser
class _Parser:
    """Recursive descent over the grammar

    ``expr := term (("+"|"-") term)*``,
    ``term := factor (("*"|"/") factor)*``,
    ``factor := ("+"|"-") factor | power``,
    ``power := atom ("^" factor)?``,
    ``atom := number | "s" | "exp" "(" expr ")" | "(" expr ")"``.
    """

    def __init__(self, text: str) -> None:
        self.text = text
        self.tokens = _tokenize(text)
        self.index = 0
        self.depth = 0

    # -- helpers
    @property
    def token(self) -> _Token:
        return self.tokens[self.index]

    def advance(self) -> _Token:
        token = self.tokens[self.index]
        self.index += 1
        return token

    def error(self, message: str, position: int) -> ExpressionError:
        return ExpressionError(message, expression=self.text, position=position)

    def checked(self, value: _Value, position: int) -> _Value:
        """``value`` if its degrees and exact coefficients stay within the parser's limits."""
        for poly, what in ((value.num, "numerator"), (value.den, "denominator")):
            if poly.size - 1 > _MAX_DEGREE:
                raise self.error(
                    f"the {what} reaches degree {poly.size - 1}, more than {_MAX_DEGREE}; "
                    "such a model is not numerically usable",
                    position,
                )
            for c in poly:
                if max(c.numerator.bit_length(), c.denominator.bit_length()) > _MAX_BITS:
                    raise self.error("the coefficients grow beyond double precision; rescale the expression", position)
        return value

    # -- grammar
    def parse(self) -> _Value:
        if self.token.kind == "end":
            raise self.error("the plant expression is empty; write e.g. 2*exp(-0.2*s)/(s+1)", 0)
        value = self.expr()
        token = self.token
        if token.kind == ")":
            raise self.error("unmatched ')': there is no '(' to close", token.pos)
        if token.kind != "end":
            raise self.error(self._missing_operator(token), token.pos)
        return value

    @staticmethod
    def _missing_operator(token: _Token) -> str:
        return (
            f"expected an operator (+ - * / ^) before {token.text!r}; products need an explicit '*', "
            "as in 2*s or (s+1)*(s+2)"
        )

    def expr(self) -> _Value:
        value = self.term()
        while self.token.kind == "op" and self.token.text in "+-":
            op = self.advance()
            right = self.term()
            value = self._add(value, right, subtract=op.text == "-", pos=op.pos)
        return value

    def term(self) -> _Value:
        value = self.factor()
        while self.token.kind == "op" and self.token.text in "*/":
            op = self.advance()
            start = self.token.pos
            right = self.factor()
            if op.text == "*":
                value = self.checked(
                    _Value(
                        _trim(np.polymul(value.num, right.num)),
                        _trim(np.polymul(value.den, right.den)),
                        value.delay + right.delay,
                        right.origin if right.delay else value.origin,
                    ),
                    op.pos,
                )
            else:
                if right.is_zero:
                    raise self.error("division by zero: the divisor is identically zero", start)
                value = self.checked(
                    _Value(
                        _trim(np.polymul(value.num, right.den)),
                        _trim(np.polymul(value.den, right.num)),
                        value.delay - right.delay,
                        op.pos if right.delay else value.origin,
                    ),
                    op.pos,
                )
        return value

    def factor(self) -> _Value:
        # every cycle of the recursive descent passes here: bound it before Python's stack is
        self.depth += 1
        if self.depth > _MAX_DEPTH:
            raise self.error(f"the expression nests more than {_MAX_DEPTH} levels deep; simplify it", self.token.pos)
        try:
            return self._factor()
        finally:
            self.depth -= 1

    def _factor(self) -> _Value:
        if self.token.kind == "op" and self.token.text in "+-":
            op = self.advance()
            operand = self.factor()
            if op.text == "+":
                return operand
            return _Value(-operand.num, operand.den, operand.delay, operand.origin)
        return self.power()

    def power(self) -> _Value:
        base = self.atom()
        if not (self.token.kind == "op" and self.token.text == "^"):
            return base
        self.advance()
        start = self.token.pos
        exponent = self.factor()
        if not exponent.is_constant:
            raise self.error("the exponent must be a constant non-negative integer, not an expression in s", start)
        value = exponent.constant()
        if value.denominator != 1 or value < 0:
            raise self.error(
                f"the exponent must be a non-negative integer, found {_show(value)}; write 1/s^n for negative powers",
                start,
            )
        n = int(value)
        if n > _MAX_EXPONENT:
            raise self.error(
                f"the exponent {n} is larger than {_MAX_EXPONENT}; such a model is not numerically usable", start
            )
        num, den = _poly(Fraction(1)), _poly(Fraction(1))
        for _ in range(n):
            num = np.polymul(num, base.num)
            den = np.polymul(den, base.den)
            self.checked(_Value(num, den, Fraction(0), start), start)
        return _Value(_trim(num), _trim(den), base.delay * n, base.origin)

    def atom(self) -> _Value:
        token = self.token
        if token.kind == "num":
            self.advance()
            return _constant(self._number(token), token.pos)
        if token.kind == "ident":
            return self._identifier()
        if token.kind == "(":
            self.advance()
            inner = self.expr()
            self._close(token)
            return inner
        if token.kind == "end":
            previous = self.tokens[self.index - 1] if self.index else token
            raise self.error(
                f"the expression ends after {previous.text!r}; expected a number, s, exp(...) or '('",
                previous.pos,
            )
        if token.kind == ")":
            previous = self.tokens[self.index - 1]
            if previous.kind == "(":
                raise self.error("empty parentheses '()'", previous.pos)
            raise self.error(f"expected a number, s, exp(...) or '(' after {previous.text!r}, found ')'", token.pos)
        raise self.error(f"expected a number, s, exp(...) or '(' here, found the operator {token.text!r}", token.pos)

    def _number(self, token: _Token) -> Fraction:
        """The exact value of a number literal, refusing what a double cannot hold."""
        text = token.text.lower()
        mantissa, _, exponent = text.partition("e")
        digits = mantissa.replace(".", "").strip("0")
        if not digits:
            return Fraction(0)
        if len(mantissa) > _MAX_DIGITS:
            raise self.error(
                f"the number has more than {_MAX_DIGITS} digits; write it with an exponent (e.g. 1.5e-3)", token.pos
            )
        power = exponent.lstrip("+-").lstrip("0")
        if len(power) > 3 or (exponent and abs(int(exponent)) > _MAX_DECIMAL_EXPONENT):
            what = "underflows" if exponent.startswith("-") else "overflows"
            raise self.error(f"the number {token.text} {what} double precision", token.pos)
        number = float(token.text)
        if not math.isfinite(number):
            raise self.error(f"the number {token.text} overflows double precision", token.pos)
        if number == 0:
            raise self.error(f"the number {token.text} underflows double precision (it rounds to 0)", token.pos)
        return Fraction(token.text)

    def _close(self, opening: _Token) -> None:
        token = self.token
        if token.kind == ")":
            self.advance()
            return
        if token.kind == "end":
            raise self.error("unclosed '(': add the matching ')'", opening.pos)
        raise self.error(self._missing_operator(token), token.pos)

    def _identifier(self) -> _Value:
        token = self.advance()
        word = token.text
        if word == "s":
            return _Value(_poly(Fraction(1), Fraction(0)), _poly(Fraction(1)), Fraction(0), token.pos)
        if word == "exp":
            if self.token.kind != "(":
                raise self.error("exp must be followed by '(' as in exp(-0.2*s)", self.token.pos)
            opening = self.advance()
            argument = self.expr()
            self._close(opening)
            return self._exp(argument, opening.pos + 1)
        if word.lower() in {"nan", "inf", "infinity"}:
            raise self.error(f"{word!r} is not a finite number; plant coefficients must be finite", token.pos)
        if self.token.kind == "(":
            raise self.error(f"unknown function {word!r}; only exp(-L*s) is available", token.pos)
        hint = (
            "; did you mean 's'?"
            if word == "S"
            else ("; write exp(...) for the exponential" if word == "e" else "; the Laplace variable is 's'")
        )
        raise self.error(f"unknown identifier {word!r}{hint}", token.pos)

    def _exp(self, argument: _Value, pos: int) -> _Value:
        usage = "the argument of exp must be -L*s + c with a dead time L >= 0 (e.g. exp(-0.2*s))"
        if argument.delay != 0 or argument.den.size != 1 or argument.num.size > 2:
            raise self.error(usage, pos)
        coefficients = [c / argument.den[0] for c in argument.num]
        slope, offset = coefficients if len(coefficients) == 2 else (Fraction(0), coefficients[0])
        if slope > 0:
            raise self.error(
                f"exp({_show(slope)}*s) is a prediction (negative dead time), which no physical plant has; "
                "a dead time L is written exp(-L*s)",
                pos,
            )
        try:
            gain = Fraction(1) if offset == 0 else Fraction(math.exp(offset))
        except OverflowError as exc:
            raise self.error(f"exp({_show(offset)}) overflows double precision", pos) from exc
        return _Value(_poly(gain), _poly(Fraction(1)), -slope, pos)

    def _add(self, left: _Value, right: _Value, *, subtract: bool, pos: int) -> _Value:
        sign = -1 if subtract else 1
        if right.is_zero:
            return left
        if left.is_zero:
            return _Value(sign * right.num, right.den, right.delay, right.origin)
        if left.delay != right.delay:
            raise self.error(
                f"cannot {'subtract' if subtract else 'add'} terms with different dead times "
                f"({_show(left.delay)} s and {_show(right.delay)} s): the result is not a rational "
                "function times one delay. Factor the common delay out or use a Padé approximation",
                pos,
            )
        if np.array_equal(left.den, right.den):
            num, den = np.polyadd(left.num, sign * right.num), left.den
        else:
            num = np.polyadd(np.polymul(left.num, right.den), sign * np.polymul(right.num, left.den))
            den = np.polymul(left.den, right.den)
        return self.checked(_Value(_trim(num), _trim(den), left.delay, left.origin), pos)


def _show(value: Fraction) -> str:
    return f"{float(value):g}"


# ---------------------------------------------------------------------- model triples
_TRIPLES = {
    "fopdt": ("K", "T", "L"),
    "sopdt": ("K", "T1", "T2", "L"),
}


def _parse_triple(text: str, kind: str, start: int, labels: PlantLabels) -> Plant:
    keys = _TRIPLES[kind]
    values: dict[str, float] = {}
    positions: dict[str, int] = {}
    cursor = start
    for item in text[start:].split(","):
        item_start = cursor
        cursor += len(item) + 1
        item_pos = item_start + len(item) - len(item.lstrip())
        if not item.strip():
            raise ExpressionError(
                f"empty entry in the {kind} parameters; write e.g. {_example(kind)}", expression=text, position=item_pos
            )
        key_text, equals, raw = item.partition("=")
        key = next((k for k in keys if k.lower() == key_text.strip().lower()), None)
        if not equals:
            raise ExpressionError(
                f"expected key=value, found {item.strip()!r}; write e.g. {_example(kind)}",
                expression=text,
                position=item_pos,
            )
        if key is None:
            raise ExpressionError(
                f"unknown {kind} parameter {key_text.strip()!r}; the parameters are {', '.join(keys)}",
                expression=text,
                position=item_pos,
            )
        if key in values:
            raise ExpressionError(f"{kind} parameter {key} is given twice", expression=text, position=item_pos)
        value_pos = item_start + item.index("=") + 1 + len(raw) - len(raw.lstrip())
        try:
            number = float(raw.strip()) if key == "K" else parse_quantity(raw.strip(), "time")
        except ValueError as exc:
            what = "a number" if key == "K" else "a time in seconds or with a unit (e.g. 20 ms)"
            raise ExpressionError(
                f"{kind} parameter {key} must be {what}, found {raw.strip()!r}", expression=text, position=value_pos
            ) from exc
        if not math.isfinite(number):
            raise ExpressionError(
                f"{kind} parameter {key} must be finite, found {raw.strip()!r}", expression=text, position=value_pos
            )
        values[key], positions[key] = number, value_pos
    missing = [k for k in keys if k not in values]
    if missing:
        raise ExpressionError(
            f"{kind} needs {', '.join(keys)}; missing {', '.join(missing)}", expression=text, position=len(text)
        )
    if values["K"] == 0:
        raise ExpressionError(
            f"{kind} gain K is zero: the plant would not respond", expression=text, position=positions["K"]
        )
    for key in keys[1:-1]:
        if values[key] <= 0:
            raise ExpressionError(
                f"{kind} time constant {key} must be > 0 s, found {values[key]:g}",
                expression=text,
                position=positions[key],
            )
    if values["L"] < 0:
        raise ExpressionError(
            f"{kind} dead time L must be >= 0 s, found {values['L']:g}", expression=text, position=positions["L"]
        )
    den = np.array([1.0])
    for key in keys[1:-1]:
        den = np.polymul(den, [values[key], 1.0])
    return Plant.from_tf([values["K"]], den, values["L"], **labels)


def _example(kind: str) -> str:
    return "fopdt:K=2,T=1,L=0.2" if kind == "fopdt" else "sopdt:K=1,T1=2,T2=0.5,L=0.1"


# ---------------------------------------------------------------------- public API
def parse_plant(
    text: str,
    *,
    name: str | None = None,
    input_unit: str = "",
    output_unit: str = "",
) -> Plant:
    """Parse a SISO plant expression or an FOPDT/SOPDT triple.

    Parameters
    ----------
    text
        ``"2*exp(-0.2*s)/(s+1)"``, ``"1/(s*(0.1*s+1)*(0.2*s+1))"``,
        ``"fopdt:K=2,T=1,L=0.2"`` or ``"sopdt:K=1,T1=2,T2=0.5,L=0.1"``.
    name
        Label of the plant; defaults to the expression itself.
    input_unit, output_unit
        Units of the plant's input and output signals (e.g. ``"A"``, ``"um"``).

    Returns
    -------
    Plant
        ``Plant.from_tf(num, den, delay)`` with the denominator monic; its
        ``tf_data`` holds the polynomials exactly as written (no cancellation).

    Raises
    ------
    ExpressionError
        With ``position`` at the offending character: unknown identifiers,
        unbalanced parentheses, a dangling operator, negative or fractional
        exponents, an improper or identically zero transfer function, division
        by zero, ``exp(+L*s)``, non-finite numbers, sums of terms with different
        dead times.

    Examples
    --------
    >>> plant = parse_plant("2*exp(-0.2*s)/(s+1)")
    >>> plant.tf()[0], plant.input_delay
    (array([2.]), (0.2,))
    """
    if not isinstance(text, str):
        raise ExpressionError(
            f"a plant expression must be a string, found {type(text).__name__}", expression=repr(text), position=0
        )
    labels: PlantLabels = {"name": name if name is not None else text.strip()}
    if input_unit:
        labels["input_units"] = (input_unit,)
    if output_unit:
        labels["output_units"] = (output_unit,)

    head = re.match(r"\s*(fopdt|sopdt)\s*:", text, flags=re.IGNORECASE)
    if head is not None:
        return _parse_triple(text, head.group(1).lower(), head.end(), labels)

    if len(text) > _MAX_LENGTH:
        raise ExpressionError(
            f"the plant expression has {len(text)} characters, more than {_MAX_LENGTH}; "
            "give a long model as transfer_function or state_space in the spec",
            expression=text[:60] + "...",
            position=0,
        )
    value = _Parser(text).parse()
    if value.is_zero:
        raise ExpressionError("the transfer function is identically zero", expression=text, position=0)
    if value.delay < 0:
        raise ExpressionError(
            f"the total dead time is negative ({_show(value.delay)} s): dividing by a delay makes the plant non-causal",
            expression=text,
            position=value.origin,
        )
    degree_num, degree_den = value.num.size - 1, value.den.size - 1
    if degree_num > degree_den:
        raise ExpressionError(
            f"the transfer function is improper (numerator degree {degree_num} > denominator degree "
            f"{degree_den}); a physical plant needs at least as many poles as zeros, add the actuator "
            "or sensor lag that limits its bandwidth",
            expression=text,
            position=0,
        )
    lead = value.den[0]
    num = np.array([float(c / lead) for c in value.num])
    den = np.array([float(c / lead) for c in value.den])
    if not (np.all(np.isfinite(num)) and np.all(np.isfinite(den))):
        raise ExpressionError(
            "the coefficients overflow double precision; rescale the expression", expression=text, position=0
        )
    return Plant.from_tf(num, den, float(value.delay), **labels)
