"""Controller strings such as ``"pid:kp=3,ki=7.5,kd=0.3,tf=0.01"``, as the command line takes them."""

from __future__ import annotations

from pidsynth.controller.gains import PIDGains
from pidsynth.errors import ExpressionError, did_you_mean
from pidsynth.units import parse_quantity

__all__ = ["parse_controller"]

_CONTROLLER_KEYS = ("kp", "ki", "kd", "tf", "ti", "td", "n", "b", "c")
_TIME_KEYS = ("tf", "ti", "td")


def parse_controller(text: str) -> PIDGains:
    """Parse ``"pid:kp=3,ki=7.5,kd=0.3,tf=0.01"`` into :class:`PIDGains`.

    The structure (``p``, ``pi``, ``pd``, ``pid``) comes first. Keys: ``kp``;
    ``ki`` or ``ti`` (integral time); ``kd`` or ``td`` (derivative time);
    ``tf`` or ``n`` (derivative filter ``tf = td/n``, default ``n = 10``);
    setpoint weights ``b``, ``c``. Times may carry a unit (``ti=400 ms``).
    Every term of the structure must be given, and only those.

    Raises
    ------
    ExpressionError
        With the position of the offending character.
    """

    def fail(message: str, position: int) -> ExpressionError:
        return ExpressionError(message, expression=text, position=max(0, min(position, len(text))))

    head, colon, body = text.partition(":")
    structure = head.strip().lower()
    if not colon or structure not in ("p", "pi", "pd", "pid"):
        raise fail(
            f"expected a controller such as 'pid:kp=1,ki=2,kd=0.1' (structure p, pi, pd or pid first), "
            f"found {head.strip()!r}",
            0,
        )
    values: dict[str, float] = {}
    offset = len(head) + 1
    for item in body.split(","):
        start = offset + len(item) - len(item.lstrip())
        offset += len(item) + 1
        if not item.strip():
            raise fail("expected key=value, found nothing", start)
        key, equals, raw = item.partition("=")
        key = key.strip().lower()
        if not equals:
            raise fail(f"expected key=value, found {item.strip()!r}", start)
        if key not in _CONTROLLER_KEYS:
            hint = did_you_mean(key, _CONTROLLER_KEYS) or f"; keys are {', '.join(_CONTROLLER_KEYS)}"
            raise fail(f"unknown key {key!r}{hint}", start)
        if key in values:
            raise fail(f"{key} is given twice", start)
        value_at = start + len(item.strip()) - len(raw.strip()) if raw.strip() else start + len(item.strip())
        try:
            number = parse_quantity(raw.strip(), "time" if key in _TIME_KEYS else "ratio")
        except ValueError as exc:
            raise fail(f"{key}: {exc}", value_at) from None
        values[key] = number
    position = {key: text.find(key) for key in values}

    def forbid(keys: tuple[str, ...], why: str) -> None:
        for key in keys:
            if key in values:
                raise fail(f"a {structure!r} controller {why}; use 'pid:' or remove {key}", position[key])

    for a, b in (("ki", "ti"), ("kd", "td"), ("tf", "n")):
        if a in values and b in values:
            raise fail(f"give {a} or {b}, not both", position[b])
    if "kp" not in values:
        raise fail("kp is required", len(text))
    if "i" not in structure:
        forbid(("ki", "ti"), "has no integral term")
    elif "ki" not in values and "ti" not in values:
        raise fail(f"a {structure!r} controller needs ki or ti", len(text))
    if "d" not in structure:
        forbid(("kd", "td", "tf", "n"), "has no derivative term")
    elif "kd" not in values and "td" not in values:
        raise fail(f"a {structure!r} controller needs kd or td", len(text))
    for key, low in (("ti", 0.0), ("n", 0.0)):
        if key in values and not values[key] > low:
            raise fail(f"{key} must be > 0, found {values[key]:g}", position[key])
    for key in ("td", "tf"):
        if key in values and values[key] < 0:
            raise fail(f"{key} must be >= 0, found {values[key]:g}", position[key])
    kp = values["kp"]
    ki = values.get("ki", kp / values["ti"] if "ti" in values else 0.0)
    kd = values.get("kd", kp * values["td"] if "td" in values else 0.0)
    tf = values.get("tf")
    if tf is None and kd:
        if kp == 0:
            raise fail("with kp = 0 the filter tf = td/n is undefined; give tf", len(text))
        tf = abs(kd / kp) / values.get("n", 10.0)
    return PIDGains(kp=kp, ki=ki, kd=kd, tf=tf or 0.0, b=values.get("b", 1.0), c=values.get("c", 1.0))
