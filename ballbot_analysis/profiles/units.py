"""Physical quantities in config files.

A dimensioned value is a string with a unit (``"10 cm"``, ``"3.0 deg/m"``),
converted with pint; a bare number is an error (``zenith = 45`` could be degrees or
radians), except 0, which is the same in every unit. A unit of the wrong dimension,
NaN and infinity are errors that say what was expected and what was found.
"""

from __future__ import annotations

import math
import re
from functools import lru_cache
from typing import Annotated, Any

from pydantic import BeforeValidator


@lru_cache(maxsize=1)
def _registry() -> Any:
    import pint  # imported lazily: only string quantities need it

    return pint.UnitRegistry()


_DEG = math.pi / 180
#: the common spellings of each stored unit, converted without pint (whose registry
#: takes most of a second to build, at every command's start): the same factors pint
#: applies, as ``value * factor`` (bit for bit the same floats); any other spelling goes
#: through pint
_FAST: dict[str, dict[str, float]] = {
    "kg": {"kg": 1.0, "g": 1e-3},
    "m": {"m": 1.0, "cm": 1e-2, "mm": 1e-3},
    "s": {"s": 1.0, "ms": 1e-3},
    "kg*m**2": {"kg*m^2": 1.0},
    "m/s**2": {"m/s^2": 1.0},
    "rad": {"rad": 1.0, "deg": _DEG},
    "rad/s": {"rad/s": 1.0, "deg/s": _DEG},
    "rad/m": {"rad/m": 1.0, "deg/m": _DEG},
    "rad*s/m": {"rad*s/m": 1.0, "deg*s/m": _DEG},
    "N": {"N": 1.0},
    "N*m": {"N*m": 1.0},
    "N*m*s/rad": {"N*m*s/rad": 1.0},
    "Hz": {"Hz": 1.0},
}
_SIMPLE = re.compile(r"\s*([+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)\s+([A-Za-z*/^0-9]+)\s*")


def _fast(value: str, unit: str) -> float | None:
    """``value`` in ``unit`` when it is a plain ``"<number> <unit>"`` in one of the
    spellings of :data:`_FAST`, else None (pint decides)."""
    m = _SIMPLE.fullmatch(value)
    factor = _FAST.get(unit, {}).get(m.group(2).replace("**", "^")) if m else None
    return None if factor is None or m is None else float(m.group(1)) * factor


def _finite(v: float, value: Any, unit: str) -> float:
    if not math.isfinite(v):
        raise ValueError(f"expected a finite quantity in {unit}, found {value!r}")
    return v


def to_si(value: Any, unit: str, *, require_unit: bool = False) -> float:
    """Convert ``value`` (number or ``"<number> <unit>"`` string) to ``unit``.

    With ``require_unit`` a bare number (or a string holding only a number) is an error
    unless it is 0."""
    if isinstance(value, bool):
        raise ValueError(f"expected a number in {unit} or a string like '1.0 {unit}', "
                         f"found {value!r}")
    if isinstance(value, int | float):
        v = _finite(float(value), value, unit)
        if require_unit and v != 0:
            eg = f"'{value} deg' or '{value} rad'" if unit == "rad" else f"'{value} {unit}'"
            raise ValueError(f"expected a quantity with a unit, e.g. {eg}, found the bare "
                             f"number {value!r}")
        return v
    if not isinstance(value, str):
        raise ValueError(
            f"expected a number in {unit} or a string like '1.0 {unit}', "
            f"found {type(value).__name__}"
        )
    fast = _fast(value, unit)
    if fast is not None:
        return _finite(fast, value, unit)
    import pint

    ureg = _registry()
    try:
        quantity = ureg.Quantity(value)
    except (pint.errors.UndefinedUnitError, pint.errors.DefinitionSyntaxError, ValueError,
            AttributeError, TypeError) as err:
        raise ValueError(
            f"expected a quantity in {unit}, found unparsable {value!r} ({err})") from err
    if not isinstance(quantity, ureg.Quantity) or (
            quantity.dimensionless and str(quantity.units) == "dimensionless"
            and not ureg.Quantity(1, unit).dimensionless):  # a bare number in a string
        return to_si(float(quantity.magnitude if isinstance(quantity, ureg.Quantity)
                           else quantity), unit, require_unit=require_unit)
    try:
        return _finite(float(quantity.to(unit).magnitude), value, unit)
    except pint.errors.DimensionalityError as err:
        raise ValueError(
            f"expected a quantity in {unit}, found {value!r} (unit '{quantity.units:~}' "
            f"has dimension {quantity.dimensionality}, not that of {unit})"
        ) from err


class SIUnit(str):
    """The SI unit a profile value is stored in (metadata of :func:`quantity` types)."""

    __slots__ = ()


def quantity(unit: str) -> Any:
    """An annotated float type for pydantic that accepts numbers and unit strings."""
    return Annotated[float, BeforeValidator(lambda v: to_si(v, unit, require_unit=True)),
                     SIUnit(unit)]


Mass = quantity("kg")
Length = quantity("m")
Inertia = quantity("kg*m**2")
Acceleration = quantity("m/s**2")
Angle = quantity("rad")
AngularRate = quantity("rad/s")
Force = quantity("N")
Torque = quantity("N*m")
Frequency = quantity("Hz")
ViscousFriction = quantity("N*m*s/rad")
