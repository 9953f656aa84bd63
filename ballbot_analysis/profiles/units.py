"""Physical quantities in config files.

A value is either a plain number, taken in the key's SI unit, or a string with a
unit (``"10 cm"``, ``"3.0 deg/m"``), converted with pint. A unit of the wrong
dimension is an error that says what was expected and what was found.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Annotated, Any

from pydantic import BeforeValidator


@lru_cache(maxsize=1)
def _registry() -> Any:
    import pint  # imported lazily: only string quantities need it

    return pint.UnitRegistry()


def to_si(value: Any, unit: str) -> float:
    """Convert ``value`` (number or ``"<number> <unit>"`` string) to ``unit``."""
    if isinstance(value, bool):
        raise ValueError(f"expected a number in {unit} or a string like '1.0 {unit}', "
                         f"found {value!r}")
    if isinstance(value, int | float):
        return float(value)
    if not isinstance(value, str):
        raise ValueError(
            f"expected a number in {unit} or a string like '1.0 {unit}', "
            f"found {type(value).__name__}"
        )
    import pint

    ureg = _registry()
    try:
        quantity = ureg.Quantity(value)
    except (pint.errors.UndefinedUnitError, pint.errors.DefinitionSyntaxError, ValueError,
            AttributeError, TypeError) as err:
        raise ValueError(
            f"expected a quantity in {unit}, found unparsable {value!r} ({err})") from err
    if not isinstance(quantity, ureg.Quantity):  # a bare number in a string
        return float(quantity)
    try:
        return float(quantity.to(unit).magnitude)
    except pint.errors.DimensionalityError as err:
        raise ValueError(
            f"expected a quantity in {unit}, found {value!r} (unit '{quantity.units:~}' "
            f"has dimension {quantity.dimensionality}, not that of {unit})"
        ) from err


def quantity(unit: str) -> Any:
    """An annotated float type for pydantic that accepts numbers and unit strings."""
    return Annotated[float, BeforeValidator(lambda v: to_si(v, unit))]


Mass = quantity("kg")
Length = quantity("m")
Inertia = quantity("kg*m**2")
Acceleration = quantity("m/s**2")
Angle = quantity("rad")
AngularRate = quantity("rad/s")
Force = quantity("N")
Torque = quantity("N*m")
Frequency = quantity("Hz")
Duration = quantity("s")
ViscousFriction = quantity("N*m*s/rad")
