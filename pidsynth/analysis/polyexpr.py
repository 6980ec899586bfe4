"""Parse the expressions of the classical toolbox: polynomials and ratios in ``s`` or ``z`` with a gain ``K``.

``pidsynth analyze --routh/--jury/--root-locus/--w-plane`` take a characteristic
polynomial (``"s^3 + 3*s^2 + 2*s + K"``, ``"z^3 + 0.8z^2 + 0.17z + 0.01"``),
an open loop ``L`` whose characteristic equation is ``1 + L = 0``
(``"K*(z+1)/(z-1)^2"``, ``"1/(s*(s+1)*(s+2))"``), or a list of coefficients,
highest power first (``"[1, 0.8, 0.17, 0.01]"``, ``"[1, 3, 2, K]"``).

Syntax
------
numbers (``2``, ``0.1``, ``1e-3``); the variable ``s`` or ``z`` (not both);
the gain ``K``; ``+ - * /``; powers ``^`` or ``**`` with non-negative integer
exponents; parentheses; ``exp(...)`` of a constant (``exp(-0.001)`` is the
number e^-0.001), or in ``s`` of an affine argument with non-positive slope
(``exp(-0.2*s)`` is a dead time of 0.2 s). A product may be written without
``*`` as in the textbooks (``0.8z^2``, ``2K``, ``K(z+1)``, ``(s+1)(s+2)``);
such a product binds tighter than ``*`` and ``/``, so ``K/(z-1)(z-2)`` is
``K/((z-1)(z-2))``. Unicode minus and multiplication signs are accepted.

The arithmetic is exact (:class:`fractions.Fraction`; decimal literals are the
decimal values), and nothing is cancelled: ``s/s`` stays a ratio.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from fractions import Fraction

from pidsynth.analysis.gainpoly import GainPolynomial
from pidsynth.errors import ExpressionError, did_you_mean

__all__ = ["ParsedExpression", "parse_expression"]

_MAX_LENGTH = 10_000
_MAX_DEPTH = 100
_MAX_DEGREE = 64
_MAX_DIGITS = 64
_VARIABLES = ("s", "z")
_GAIN = "K"
_NAMES = (*_VARIABLES, _GAIN, "exp")

_NUMBER = re.compile(r"(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")
_IDENT = re.compile(r"[A-Za-z_][A-Za-z_0-9]*")
_ALIASES = {"\u2212": "-", "\u00d7": "*", "\u00b7": "*"}

Monomials = dict[tuple[int, int], Fraction]  # (power of the variable, power of K) -> coefficient


@dataclass(frozen=True)
class ParsedExpression:
    """A parsed expression: ``numerator/denominator · exp(-delay·s)``.

    Attributes
    ----------
    text
        The expression as given.
    variable
        ``"s"`` or ``"z"``, or None when neither appears (a constant, or a coefficient list).
    numerator, denominator
        Polynomials in the variable with coefficients polynomial in K; the
        denominator is 1 for a polynomial (a constant denominator is divided out).
    delay
        Dead time in seconds (``exp(-L*s)`` factors; 0 without).
    coefficient_list
        True when the expression was a list ``[a_n, ..., a_0]``.
    """

    text: str
    variable: str | None
    numerator: GainPolynomial
    denominator: GainPolynomial
    delay: Fraction
    coefficient_list: bool

    @property
    def is_polynomial(self) -> bool:
        """True when the expression is a polynomial (no denominator and no dead time)."""
        return self.denominator.degree == 0 and not self.denominator.has_gain and self.delay == 0

    @property
    def has_gain(self) -> bool:
        return self.numerator.has_gain or self.denominator.has_gain

    def characteristic(self, variable: str | None = None) -> GainPolynomial:
        """The characteristic polynomial: the polynomial itself, or ``den + num`` of ``1 + num/den = 0``.

        ``variable`` names the variable of an expression that has none (a
        coefficient list or a constant); it does not rename an ``s`` or ``z`` that was written.

        Raises
        ------
        ExpressionError
            With a dead time (``1 + L e^{-Ls} = 0`` has no polynomial).
        """
        if self.delay:
            raise ExpressionError(
                f"the dead time exp(-{float(self.delay):g}*s) has no characteristic polynomial; "
                "sample the plant (--sample-time) for a discrete one",
                expression=self.text,
                position=max(0, self.text.find("exp")),
            )
        name = self.variable or variable or "s"
        if self.is_polynomial:
            return GainPolynomial(self.numerator.coefficients, name)
        return _poly_of(_add(_monomials(self.denominator), _monomials(self.numerator)), name)


# ---------------------------------------------------------------------- exact bivariate values
def _clean(m: Monomials) -> Monomials:
    return {k: v for k, v in m.items() if v != 0}


def _add(a: Monomials, b: Monomials, sign: int = 1) -> Monomials:
    out = dict(a)
    for k, v in b.items():
        out[k] = out.get(k, Fraction(0)) + sign * v
    return _clean(out)


def _mul(a: Monomials, b: Monomials) -> Monomials:
    out: Monomials = {}
    for (i, j), v in a.items():
        for (p, q), w in b.items():
            out[(i + p, j + q)] = out.get((i + p, j + q), Fraction(0)) + v * w
    return _clean(out)


def _constant(value: Fraction) -> Monomials:
    return _clean({(0, 0): value})


def _degrees(m: Monomials) -> tuple[int, int]:
    return max((i for i, _ in m), default=0), max((j for _, j in m), default=0)


def _monomials(poly: GainPolynomial) -> Monomials:
    n = poly.degree
    return _clean({(n - i, j): c for i, entry in enumerate(poly.coefficients) for j, c in enumerate(entry)})


def _poly_of(m: Monomials, variable: str) -> GainPolynomial:
    n, g = _degrees(m)
    rows = tuple(tuple(m.get((n - i, j), Fraction(0)) for j in range(g + 1)) for i in range(n + 1))
    return GainPolynomial(rows, variable)


@dataclass(frozen=True)
class _Value:
    num: Monomials
    den: Monomials
    delay: Fraction
    origin: int

    @property
    def is_constant(self) -> bool:
        return set(self.num) <= {(0, 0)} and set(self.den) <= {(0, 0)} and self.delay == 0

    def constant(self) -> Fraction:
        return self.num.get((0, 0), Fraction(0)) / self.den[(0, 0)]


@dataclass(frozen=True)
class _Token:
    kind: str  # "num", "ident", "op", "(", ")", "[", "]", ",", "end"
    text: str
    pos: int


def _tokenize(text: str) -> list[_Token]:
    tokens: list[_Token] = []
    i = 0
    while i < len(text):
        ch = _ALIASES.get(text[i], text[i])
        if ch.isspace():
            i += 1
        elif ch.isdigit() or (ch == "." and i + 1 < len(text) and text[i + 1].isdigit()):
            match = _NUMBER.match(text, i)
            number = match.group() if match else ch
            tokens.append(_Token("num", number, i))
            i += len(number)
        elif ch.isalpha() or ch == "_":
            match = _IDENT.match(text, i)
            word = match.group() if match else ch
            tokens.append(_Token("ident", word, i))
            i += len(word)
        elif text.startswith("**", i):
            tokens.append(_Token("op", "^", i))
            i += 2
        else:
            if ch in "+-*/^":
                tokens.append(_Token("op", ch, i))
            elif ch in "()[],":
                tokens.append(_Token(ch, ch, i))
            else:
                raise ExpressionError(
                    f"unexpected character {text[i]!r}; an expression uses numbers, s or z, K, "
                    "+ - * / ^ and parentheses",
                    expression=text,
                    position=i,
                )
            i += 1
    tokens.append(_Token("end", "", len(text)))
    return tokens


class _Parser:
    """Recursive descent over the grammar in the module notes."""

    def __init__(self, text: str) -> None:
        self.text = text
        self.tokens = _tokenize(text)
        self.index = 0
        self.depth = 0
        self.variable: str | None = None

    @property
    def token(self) -> _Token:
        return self.tokens[self.index]

    def advance(self) -> _Token:
        token = self.tokens[self.index]
        self.index += 1
        return token

    def error(self, message: str, position: int) -> ExpressionError:
        return ExpressionError(message, expression=self.text, position=min(max(position, 0), len(self.text)))

    def checked(self, value: _Value) -> _Value:
        for part in (value.num, value.den):
            degree, gain = _degrees(part)
            if max(degree, gain) > _MAX_DEGREE:
                raise self.error(f"the expression's degree exceeds {_MAX_DEGREE}", value.origin)
        return value

    def expect_end(self) -> None:
        token = self.token
        if token.kind != "end":
            what = "closing parenthesis" if token.kind == ")" else repr(token.text)
            raise self.error(f"unexpected {what}; expected an operator or the end", token.pos)

    # ------------------------------------------------------------------ grammar
    def expr(self) -> _Value:
        value = self.term()
        while self.token.kind == "op" and self.token.text in "+-":
            op = self.advance()
            right = self.term()
            value = self._sum(value, right, -1 if op.text == "-" else 1, op.pos)
        return value

    def term(self) -> _Value:
        value = self.implicit()
        while self.token.kind == "op" and self.token.text in "*/":
            op = self.advance()
            right = self.implicit()
            if op.text == "*":
                value = self._product(value, right)
            else:
                if not right.num:
                    raise self.error("division by zero", op.pos)
                num, den = _mul(value.num, right.den), _mul(value.den, right.num)
                value = self.checked(_Value(num, den, value.delay - right.delay, value.origin))
        return value

    def implicit(self) -> _Value:
        value = self.unary()
        # a product written without '*' (0.8z^2, K(z+1)); two numbers side by side are a typo, not a product
        while self.token.kind in ("ident", "("):
            value = self._product(value, self.unary())
        return value

    def unary(self) -> _Value:
        token = self.token
        if token.kind == "op" and token.text in "+-":
            self.advance()
            self.depth += 1
            if self.depth > _MAX_DEPTH:
                raise self.error(f"more than {_MAX_DEPTH} nested signs or parentheses", token.pos)
            inner = self.unary()
            self.depth -= 1
            if token.text == "+":
                return inner
            return _Value(_mul(inner.num, _constant(Fraction(-1))), inner.den, inner.delay, token.pos)
        return self.power()

    def power(self) -> _Value:
        base = self.atom()
        if not (self.token.kind == "op" and self.token.text == "^"):
            return base
        op = self.advance()
        exponent = self._exponent(op)
        num, den = _constant(Fraction(1)), _constant(Fraction(1))
        for _ in range(exponent):
            num, den = _mul(num, base.num), _mul(den, base.den)
            self.checked(_Value(num, den, Fraction(0), base.origin))
        return _Value(num, den, base.delay * exponent, base.origin)

    def _exponent(self, op: _Token) -> int:
        token = self.token
        wrapped = token.kind == "("
        if wrapped:
            self.advance()
            token = self.token
        if token.kind != "num" or not token.text.isdigit():
            raise self.error("an exponent must be a non-negative integer", token.pos)
        self.advance()
        if wrapped:
            if self.token.kind != ")":
                raise self.error("expected ')' after the exponent", self.token.pos)
            self.advance()
        exponent = int(token.text)
        if exponent > _MAX_DEGREE:
            raise self.error(f"the exponent {exponent} exceeds {_MAX_DEGREE}", token.pos)
        if self.token.kind == "op" and self.token.text == "^":
            raise self.error("write a power of a power with parentheses, e.g. (s^2)^3", self.token.pos)
        return exponent

    def atom(self) -> _Value:
        token = self.token
        if token.kind == "num":
            self.advance()
            return _Value(_constant(self._number(token)), _constant(Fraction(1)), Fraction(0), token.pos)
        if token.kind == "(":
            self.advance()
            self.depth += 1
            if self.depth > _MAX_DEPTH:
                raise self.error(f"more than {_MAX_DEPTH} nested signs or parentheses", token.pos)
            inner = self.expr()
            self.depth -= 1
            if self.token.kind != ")":
                raise self.error("missing ')' for the '(' here", token.pos)
            self.advance()
            return _Value(inner.num, inner.den, inner.delay, token.pos)
        if token.kind == "ident":
            return self._identifier()
        if token.kind == "end":
            raise self.error("the expression ends where a number, s, z, K or '(' was expected", token.pos)
        raise self.error(f"expected a number, s, z, K or '(', found {token.text!r}", token.pos)

    def _number(self, token: _Token) -> Fraction:
        digits = len(re.sub(r"[eE].*$", "", token.text).replace(".", "").lstrip("0"))
        if digits > _MAX_DIGITS:
            raise self.error(f"a number with more than {_MAX_DIGITS} significant digits", token.pos)
        mantissa, _, exponent = token.text.lower().partition("e")
        if exponent and abs(int(exponent)) > 400:
            raise self.error("the number's exponent is out of range", token.pos)
        return Fraction(mantissa) * Fraction(10) ** int(exponent or 0)

    def _identifier(self) -> _Value:
        token = self.advance()
        name = token.text
        one = _constant(Fraction(1))
        if name == "exp":
            if self.token.kind != "(":
                raise self.error("exp needs an argument in parentheses, e.g. exp(-0.2*s)", self.token.pos)
            argument = self.atom()
            return self._exp(argument, token.pos)
        if name == _GAIN:
            return _Value({(0, 1): Fraction(1)}, one, Fraction(0), token.pos)
        if name in _VARIABLES:
            if self.variable is not None and self.variable != name:
                raise self.error(
                    f"the expression mixes {self.variable} and {name}; write it in s (continuous) or z (discrete)",
                    token.pos,
                )
            self.variable = name
            return _Value({(1, 0): Fraction(1)}, one, Fraction(0), token.pos)
        hint = did_you_mean(name, _NAMES) or "; the names are s or z (the variable), K (the gain) and exp"
        raise self.error(f"unknown name {name!r}{hint}", token.pos)

    def _exp(self, argument: _Value, pos: int) -> _Value:
        one = _constant(Fraction(1))
        if argument.is_constant:
            try:
                value = math.exp(float(argument.constant()))
            except OverflowError:
                raise self.error("exp(...) overflows double precision", pos) from None
            return _Value(_constant(Fraction(value)), one, Fraction(0), pos)
        degree, gain = _degrees(argument.num)
        affine = set(argument.den) <= {(0, 0)} and gain == 0 and degree == 1 and argument.delay == 0
        if not affine or self.variable != "s":
            raise self.error(
                "exp(...) must be of a number, or of an affine argument in s such as exp(-0.2*s) (a dead time)",
                pos,
            )
        slope = argument.num.get((1, 0), Fraction(0)) / argument.den[(0, 0)]
        if slope > 0:
            raise self.error("exp(+L*s) is a prediction, not a dead time; a plant needs exp(-L*s)", pos)
        offset = argument.num.get((0, 0), Fraction(0)) / argument.den[(0, 0)]
        return _Value(_constant(Fraction(math.exp(float(offset)))), one, -slope, pos)

    def _product(self, left: _Value, right: _Value) -> _Value:
        return self.checked(
            _Value(_mul(left.num, right.num), _mul(left.den, right.den), left.delay + right.delay, left.origin)
        )

    def _sum(self, left: _Value, right: _Value, sign: int, pos: int) -> _Value:
        if left.delay != right.delay and left.num and right.num:
            raise self.error(
                "the terms have different dead times; a sum of delayed terms is not a rational function "
                "times one dead time",
                pos,
            )
        num = _add(_mul(left.num, right.den), _mul(right.num, left.den), sign)
        delay = left.delay if left.num else right.delay
        return self.checked(_Value(num, _mul(left.den, right.den), delay, left.origin))

    # ------------------------------------------------------------------ a coefficient list
    def coefficient_list(self) -> list[_Value]:
        opening = self.advance()
        items = [self.expr()]
        while self.token.kind == ",":
            self.advance()
            items.append(self.expr())
        if self.token.kind != "]":
            raise self.error("missing ']' for the '[' here", opening.pos)
        self.advance()
        self.expect_end()
        for item in items:
            degree, _ = _degrees(item.num)
            if degree or _degrees(item.den) != (0, 0) or item.delay:
                raise self.error(
                    "a coefficient list holds numbers or polynomials in K (highest power first), "
                    "not expressions in s or z",
                    item.origin,
                )
        return items


def parse_expression(text: str) -> ParsedExpression:
    """Parse a polynomial, a ratio or a coefficient list (see the module notes).

    Raises
    ------
    ExpressionError
        With the position of the offending character: unknown names, unbalanced
        parentheses, negative or fractional exponents, ``s`` and ``z`` mixed,
        division by zero, an identically zero expression.

    Examples
    --------
    >>> e = parse_expression("s^3 + 3*s^2 + 2*s + K")
    >>> e.variable, e.is_polynomial, e.characteristic().text()
    ('s', True, 's^3 + 3 s^2 + 2 s + K')
    >>> parse_expression("K*(z+1)/(z-1)^2").characteristic().text()
    'z^2 + (K - 2) z + (K + 1)'
    """
    if not isinstance(text, str):
        raise ExpressionError(f"an expression must be a string, found {type(text).__name__}", expression="", position=0)
    if len(text) > _MAX_LENGTH:
        raise ExpressionError(
            f"the expression has {len(text)} characters, more than {_MAX_LENGTH}",
            expression=text[:60] + "...",
            position=0,
        )
    parser = _Parser(text)
    if parser.token.kind == "[":
        items = parser.coefficient_list()
        rows = tuple(
            tuple(item.num.get((0, j), Fraction(0)) / item.den[(0, 0)] for j in range(_degrees(item.num)[1] + 1))
            for item in items
        )
        numerator = GainPolynomial(rows, "s")
        if numerator.is_zero:
            raise ExpressionError("the polynomial is identically zero", expression=text, position=0)
        one = GainPolynomial(((Fraction(1),),), "s")
        return ParsedExpression(text, None, numerator, one, Fraction(0), True)
    value = parser.expr()
    parser.expect_end()
    if not value.num:
        raise ExpressionError("the expression is identically zero", expression=text, position=0)
    variable = parser.variable or "s"
    num, den = value.num, value.den
    if set(den) == {(0, 0)}:
        # a constant denominator is part of the coefficients
        scale = den[(0, 0)]
        num, den = {k: v / scale for k, v in num.items()}, _constant(Fraction(1))
    return ParsedExpression(text, parser.variable, _poly_of(num, variable), _poly_of(den, variable), value.delay, False)
