"""Exceptions raised by pidsynth.

Every exception subclasses a builtin so callers can catch it generically
(``except ValueError``) or precisely (``except SpecError``).
"""

from __future__ import annotations

import difflib
from collections.abc import Sequence


class PidsynthError(Exception):
    """Base class of every pidsynth exception."""


class SpecError(PidsynthError, ValueError):
    """A spec file or spec value is malformed.

    Parameters
    ----------
    message
        What was expected and what was found.
    file, line, column
        Where in the spec file (1-based line and column) the problem is, if known.
    field
        Dotted path of the offending field, e.g. ``plant.parameters.mass``.
    """

    def __init__(
        self,
        message: str,
        *,
        file: str | None = None,
        line: int | None = None,
        column: int | None = None,
        field: str | None = None,
    ) -> None:
        self.message = message
        self.file = file
        self.line = line
        self.column = column
        self.field = field
        super().__init__(self.one_line())

    def one_line(self) -> str:
        """The error as ``FILE:LINE:COL: field: message``."""
        where = ""
        if self.file is not None:
            where = self.file
            if self.line is not None:
                where += f":{self.line}"
                if self.column is not None:
                    where += f":{self.column}"
            where += ": "
        field = f"{self.field}: " if self.field else ""
        return f"{where}{field}{self.message}"


class ExpressionError(PidsynthError, ValueError):
    """A plant expression such as ``"2*exp(-0.2*s)/(s+1)"`` cannot be parsed.

    ``position`` is the 0-based index of the offending character.
    """

    def __init__(self, message: str, *, expression: str, position: int) -> None:
        self.message = message
        self.expression = expression
        self.position = position
        pointer = " " * position + "^"
        super().__init__(f"{message} at character {position + 1} of {expression!r}\n  {expression}\n  {pointer}")


class PlantError(PidsynthError, ValueError):
    """A plant model is invalid or an operation does not apply to it."""


class ModelError(PlantError):
    """A nonlinear plant model (its equations, units or operating point) is invalid.

    Parameters
    ----------
    message
        What is wrong, on one line.
    part
        Where in the model's definition: ``("equations", "h1")``,
        ``("states", "h1", "guess")``, ``("operating_point",)``; empty for the whole model.
    position
        The 0-based character inside that part's text, when the problem is in a string.
    at_key
        The problem is the name (the key) of the part, not its value.
    """

    def __init__(
        self, message: str, *, part: tuple[str | int, ...] = (), position: int | None = None, at_key: bool = False
    ) -> None:
        self.message = message
        self.part = part
        self.position = position
        self.at_key = at_key
        super().__init__(message)


class NotApplicableError(PidsynthError, ValueError):
    """A tuning rule or analysis does not apply to the given plant (the message says why)."""


class SolverError(PidsynthError, RuntimeError):
    """The optimizer failed in a way that left no usable result."""


class VerificationError(PidsynthError, RuntimeError):
    """Independent verification could not be carried out."""


def did_you_mean(word: str, options: Sequence[str]) -> str:
    """The hint for a misspelt name: ``"; did you mean 'plant'?"``, or an empty string."""
    # a transposition ('iea' for 'iae') first: difflib's ratio ranks it below other near misses
    close = [o for o in options if isinstance(word, str) and len(o) > 1 and sorted(o) == sorted(word) and o != word]
    close = close or difflib.get_close_matches(word, list(options), n=1, cutoff=0.6)
    if not close and isinstance(word, str):
        lowered = {o.lower(): o for o in options}
        close = [lowered[word.lower()]] if word.lower() in lowered else []
    return f"; did you mean {close[0]!r}?" if close else ""
