"""The report's figures, drawn side by side once its context is complete.

Drawing a figure (matplotlib's set-up of its axes and its SVG output) is most of a report's time,
and the figures do not depend on one another. The context builders ask a :class:`FigureQueue` for
each figure; they get a placeholder string, the queue draws every figure at the end
(:func:`pidsynth.workers.forked_map`: in worker processes where the machine has the cores) and puts
the SVG text in the placeholders' places. :func:`draw_now` draws at once, for a caller outside a
report.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any, Protocol

from pidsynth.workers import forked_map

__all__ = ["Draw", "FigureQueue", "draw_now"]

_MARK = "\x00pidsynth-figure-"


class Draw(Protocol):
    """Something that draws ``plot(*args, **kwargs)`` (an SVG string), now or later."""

    def __call__(self, plot: Callable[..., str], /, *args: Any, **kwargs: Any) -> str: ...


def draw_now(plot: Callable[..., str], /, *args: Any, **kwargs: Any) -> str:
    """Draw at once: the SVG text itself."""
    return plot(*args, **kwargs)


class FigureQueue:
    """Figures asked for while a context is built, drawn together by :meth:`fill`."""

    def __init__(self) -> None:
        self._tasks: list[Callable[[], Any]] = []

    def __call__(self, plot: Callable[..., str], /, *args: Any, **kwargs: Any) -> str:
        """Queue a figure; its placeholder (replaced by the SVG text in :meth:`fill`)."""
        return self.later(plot, *args, **kwargs)

    def later(self, part: Callable[..., Any], /, *args: Any, **kwargs: Any) -> str:
        """Queue any other costly, independent part of the context (its value must pickle); its placeholder."""
        self._tasks.append(functools.partial(part, *args, **kwargs))
        return f"{_MARK}{len(self._tasks) - 1}\x00"

    def __len__(self) -> int:
        return len(self._tasks)

    def fill(self, context: Any, *, meanwhile: Callable[[], object] | None = None) -> Any:
        """``context`` with every placeholder replaced by its figure (lists, tuples and dicts are walked).

        ``meanwhile`` runs in this process while the figures are drawn (e.g. compiling a template).
        """
        svgs = forked_map(self._tasks, meanwhile=meanwhile)

        def filled(value: Any) -> Any:
            if isinstance(value, str):
                if value.startswith(_MARK):
                    return svgs[int(value[len(_MARK) : -1])]
                if _MARK in value:  # (inside a longer string the figure would be lost silently)
                    raise RuntimeError("a figure's placeholder is part of a longer string: give it a value of its own")
                return value
            if isinstance(value, dict):
                return {k: filled(v) for k, v in value.items()}
            if isinstance(value, list):
                return [filled(v) for v in value]
            if isinstance(value, tuple):
                return tuple(filled(v) for v in value)
            return value

        out = filled(context)
        if _MARK in repr(out):
            # (a placeholder inside a longer string or another object: a figure would be lost silently)
            raise RuntimeError(
                "a figure placeholder was left in the report's context; put each one as a value of its own"
            )
        return out
