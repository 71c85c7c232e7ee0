"""The scenario models' field types: quantities with units, memory sizes, ids, points, and the
models' common base.

A quantity is stored in SI (see :mod:`aerocomm_cli.core.units`), parsed from a number (SI) or a
string with units; each type carries the JSON Schema ``aerocomm schema`` prints for it.
"""

from __future__ import annotations

import re
from typing import Annotated, Any

from pydantic import BaseModel, BeforeValidator, ConfigDict, WithJsonSchema

from aerocomm_cli.core import units


def _quantity(dimension: units.Dimension, *, positive: bool = False, non_negative: bool = False,
              maximum: float | None = None):
    """An annotated float field parsed from a number (SI) or a string with units; ``maximum``
    [SI] is the largest value accepted."""

    def parse(value: object) -> float:
        magnitude = dimension.parse(value)
        if positive and not magnitude > 0:
            raise ValueError(f"expected a positive {dimension.name}, got {value!r}")
        if non_negative and magnitude < 0:
            raise ValueError(f"expected a non-negative {dimension.name}, got {value!r}")
        if maximum is not None and magnitude > maximum:
            raise ValueError(f"expected a {dimension.name} of at most {maximum:g} {dimension.si_unit}, got {value!r}")
        return magnitude

    return Annotated[float, BeforeValidator(parse),
                     WithJsonSchema(quantity_json_schema(dimension, positive=positive, non_negative=non_negative,
                                                         maximum=maximum))]


def quantity_json_schema(dimension: units.Dimension, *, positive: bool = False,
                         non_negative: bool = False, maximum: float | None = None) -> dict[str, Any]:
    """The JSON Schema of a quantity: a number in SI, or a string that starts with a number
    and may name a unit (the unit's dimension is checked when the scenario is validated)."""
    number: dict[str, Any] = {"type": "number", "description": f"{dimension.name} in {dimension.si_unit}"}
    if positive:
        number["exclusiveMinimum"] = 0
    elif non_negative:
        number["minimum"] = 0
    if maximum is not None:
        number["maximum"] = maximum
    text = {"type": "string", "pattern": units._NUMBER_THEN_UNIT.pattern,
            "description": f"{dimension.name} with units, e.g. '{dimension.example}'"}
    return {
        "anyOf": [number, text],
        "description": f"{dimension.name}: a number in {dimension.si_unit} or a string with units, "
        f"e.g. '{dimension.example}'",
        "examples": [dimension.example],
    }


Length = _quantity(units.LENGTH)
PositiveTime = _quantity(units.TIME, positive=True)
PositiveSpeed = _quantity(units.SPEED, positive=True)
NonNegativeData = _quantity(units.DATA, non_negative=True)
PositiveData = _quantity(units.DATA, positive=True)
PositiveMass = _quantity(units.MASS, positive=True)
PositivePower = _quantity(units.POWER, positive=True)
PositiveFrequency = _quantity(units.FREQUENCY, positive=True)
PositiveDensity = _quantity(units.DENSITY, positive=True)
PositiveArea = _quantity(units.AREA, positive=True)
NonNegativeParasitic = _quantity(units.PARASITIC_DRAG, non_negative=True)
NonNegativeInduced = _quantity(units.INDUCED_DRAG, non_negative=True)
Force = _quantity(units.FORCE)
PositiveNumber = _quantity(units.DIMENSIONLESS, positive=True)
Number = _quantity(units.DIMENSIONLESS)
PositiveLength = _quantity(units.LENGTH, positive=True)
Angle = _quantity(units.ANGLE)
NonNegativeDecibels = _quantity(units.DECIBEL, non_negative=True)
NonNegativeSpeed = _quantity(units.SPEED, non_negative=True)
NonNegativeNumber = _quantity(units.DIMENSIONLESS, non_negative=True)

Point = tuple[Length, Length, Length]
"""``[x, y, z]`` [m], z the altitude."""

_MEMORY_EXPECTED = "expected a memory size (a number of bytes or a string like '4 GB')"


def _memory_bytes(value: object) -> float:
    """A memory size [byte]: a number is bytes; a string with units is a data amount (``"4 GB"``,
    ``"500 MB"``, ``"8 GiB"``), converted to bytes."""
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        raise ValueError(f"{_MEMORY_EXPECTED}, got {value!r}")
    try:
        magnitude = units.DATA.parse(value)
    except ValueError as error:  # the data amount's message, in the words of a memory size
        got = f"got {value!r}"
        detail = str(error).split(got, 1)[1] if got in str(error) else ""
        raise ValueError(f"{_MEMORY_EXPECTED}, {got}{detail}") from None
    split = units.split_number_unit(value) if isinstance(value, str) else None
    size_bytes = magnitude / 8 if split is not None and split[1] else magnitude
    if not size_bytes > 0:
        raise ValueError(f"expected a positive memory size, got {value!r}")
    return size_bytes


MemorySize = Annotated[float, BeforeValidator(_memory_bytes), WithJsonSchema({
    "anyOf": [{"type": "number", "exclusiveMinimum": 0, "description": "memory size in bytes"},
              {"type": "string", "pattern": units._NUMBER_THEN_UNIT.pattern,
               "description": "memory size with units, e.g. '4 GB'"}],
    "description": "memory size: a number of bytes or a string with units, e.g. '4 GB'",
    "examples": ["4 GB"],
})]
"""A memory size [byte] (:func:`_memory_bytes`)."""

_SAFE_ID = re.compile(r"[A-Za-z0-9_-]{1,64}")


def _id_text(value: object) -> object:
    """``id: 1`` means the name 1; anything but letters, digits, '_' and '-' is refused."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        value = str(value)
    if isinstance(value, str) and not _SAFE_ID.fullmatch(value):
        raise ValueError(f"expected at most 64 letters, digits, '_' or '-' (an id names files, HDF5 groups and "
                         f"--set paths), got {value!r}")
    return value


ID_JSON_SCHEMA: dict[str, Any] = {
    "anyOf": [{"type": "string", "pattern": "^[A-Za-z0-9_-]{1,64}$"}, {"type": "integer"}],
    "description": "an id: at most 64 letters, digits, '_' or '-' (a number is its text)",
}
"""The JSON Schema of an id (:data:`SafeId`)."""

SafeId = Annotated[str, BeforeValidator(_id_text), WithJsonSchema(ID_JSON_SCHEMA)]
"""A node or access point id."""


class _Model(BaseModel):
    """The base of every scenario model: unknown keys are errors, and a model is frozen."""

    model_config = ConfigDict(extra="forbid", frozen=True)
