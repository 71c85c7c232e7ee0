"""Physical quantities in scenario files: parsing with pint, checking dimensions.

A quantity is a number in SI base units, or a string with units such as
``"30 km/h"``, ``"75 MB"`` or ``"-70 dBm"``. MB and GB are decimal bytes
(1 MB = 8e6 bit), as in the paper.

The units scenarios use (:data:`_COMMON`) are converted without pint; any other unit
goes to pint's registry, built on first use (:func:`registry`), as do all error messages.
Importing pint and building its registry takes half a second (and pint imports dask
where it is installed), which a command that only reads "75 MB" should not pay.
``tests/test_startup.py`` checks every common unit against pint.
"""

from __future__ import annotations

import functools
import math
import re
from dataclasses import dataclass
from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import pint


@functools.cache
def registry() -> pint.UnitRegistry:
    """pint's unit registry, built once on first use."""
    import pint

    return pint.UnitRegistry(autoconvert_offset_to_baseunit=True)


def __getattr__(name: str) -> Any:
    if name == "ureg":  # ``units.ureg``, as before: the registry, built on first use
        return registry()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

BITS_PER_MB = 8e6
"""Decimal megabytes, as in the paper [bit/MB]."""
BITS_PER_MBIT = 1e6
KMH_PER_MPS = 3.6
J_PER_KJ = 1e3
S_PER_MIN = 60.0

_NUMBER_THEN_UNIT = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(.*?)\s*$")


@dataclass(frozen=True)
class Dimension:
    """A kind of quantity a scenario field accepts.

    Attributes
    ----------
    name
        What a user calls it ("speed"), for error messages.
    si_unit
        The SI unit numbers are taken in, and the unit values are stored in.
    example
        A string the user could have written, for error messages.
    largest
        Largest magnitude accepted [si_unit]: far beyond any UAV mission, small
        enough that the physics cannot overflow.
    """

    name: str
    si_unit: str
    example: str
    largest: float

    def parse(self, value: object) -> float:
        """Return ``value`` in :attr:`si_unit` as a finite float.

        Raises
        ------
        ValueError
            With a one-line message saying what was expected.
        """
        expected = f"expected a {self.name} (a number in {self.si_unit} or a string like '{self.example}')"
        if isinstance(value, bool) or not isinstance(value, (int, float, str)):
            raise ValueError(f"{expected}, got {value!r}")
        if isinstance(value, str):
            magnitude = _parse_string(value, self, expected)
        else:
            try:
                magnitude = float(value)
            except OverflowError:  # an integer beyond any float
                magnitude = math.inf
        if not math.isfinite(magnitude):
            raise ValueError(f"expected a finite {self.name}, got {value!r}")
        if abs(magnitude) > self.largest:
            raise ValueError(f"expected a {self.name} of at most {self.largest:g} {self.si_unit} in magnitude, got {value!r}")
        return magnitude


def split_number_unit(text: str) -> tuple[float, str] | None:
    """``"75 MB"`` -> ``(75.0, "MB")``; ``"3"`` -> ``(3.0, "")``; None if it does not start with a number."""
    match = _NUMBER_THEN_UNIT.match(text)
    return None if match is None else (float(match.group(1)), match.group(2))


def _parse_string(text: str, dimension: Dimension, expected: str) -> float:
    split = split_number_unit(text)
    if split is None:
        if text.strip().lower() in {"nan", "inf", "+inf", "-inf", ".nan", ".inf", "-.inf"}:
            raise ValueError(f"expected a finite {dimension.name}, got {text!r}")
        raise ValueError(f"{expected}, got {text!r}")
    number, unit = split
    if not unit:
        return number
    common = _COMMON.get(unit)
    if common is not None and common[0] == dimension.si_unit:
        return number * common[1] if common[1] is not None else _dbm_to_W(number)
    import pint

    try:
        quantity = registry().Quantity(number, unit)
    except Exception:  # pint's parser raises many kinds (tokenize errors among them) on text it cannot read
        raise ValueError(f"{expected}, got {text!r} (unknown unit {unit!r})") from None
    try:
        converted = quantity.to(dimension.si_unit)
    except pint.errors.DimensionalityError:
        raise ValueError(f"{expected}, got {text!r} (a {_describe(quantity)})") from None
    # pint treats information as dimensionless: a data amount must be in bits exactly, anything else in no bits.
    information = str(quantity.to_base_units().units)
    if (dimension.si_unit == "bit") != (information == "bit") or (dimension.si_unit != "bit" and "bit" in information):
        raise ValueError(f"{expected}, got {text!r}")
    return float(converted.magnitude)


def _describe(quantity: pint.Quantity) -> str:
    dims = str(quantity.dimensionality)
    return "dimensionless number" if dims == "dimensionless" else f"quantity of {dims}"


_DBM_W = 1e-3
"""0 dBm [W]; ``x dBm`` is ``1e-3 * 10^(x/10)`` W."""


def _dbm_to_W(level_dBm: float) -> float:
    """As pint computes it (numpy's exp, to the last bit); beyond any float: inf, refused as not finite."""
    import numpy

    with numpy.errstate(over="ignore"):
        return float(_DBM_W * numpy.exp(numpy.log(10.0) * (level_dBm / 10.0)))


_COMMON: dict[str, tuple[str, float | None]] = {
    "m": ("m", 1.0), "km": ("m", 1e3), "cm": ("m", 1e-2), "mm": ("m", 1e-3),
    "s": ("s", 1.0), "ms": ("s", 1e-3), "min": ("s", S_PER_MIN), "h": ("s", 3600.0),
    "m/s": ("m/s", 1.0), "km/h": ("m/s", 1 / KMH_PER_MPS),
    "bit": ("bit", 1.0), "kbit": ("bit", 1e3), "Mbit": ("bit", BITS_PER_MBIT), "Gbit": ("bit", 1e9),
    "B": ("bit", 8.0), "kB": ("bit", 8e3), "MB": ("bit", BITS_PER_MB), "GB": ("bit", 8e9),
    "kg": ("kg", 1.0), "g": ("kg", 1e-3),
    "W": ("W", 1.0), "mW": ("W", 1e-3), "kW": ("W", 1e3), "dBm": ("W", None),
    "N": ("N", 1.0),
    "Hz": ("Hz", 1.0), "kHz": ("Hz", 1e3), "MHz": ("Hz", 1e6), "GHz": ("Hz", 1e9),
    "kg/m^3": ("kg/m^3", 1.0), "m^2": ("m^2", 1.0), "kg/m": ("kg/m", 1.0), "kg*m^3/s^4": ("kg*m^3/s^4", 1.0),
    "rad": ("radian", 1.0), "radian": ("radian", 1.0), "deg": ("radian", math.pi / 180),
    "dB": ("dB", 1.0),
}
"""Units converted without pint: unit -> (the :attr:`Dimension.si_unit` it belongs to, factor to it;
None for dBm, which is logarithmic). Any other unit, or one of these in the wrong dimension, goes to pint."""

LENGTH = Dimension("length", "m", "10.83 km", 1e8)
TIME = Dimension("duration", "s", "20 min", 1e8)
SPEED = Dimension("speed", "m/s", "65 km/h", 1e4)
DATA = Dimension("data amount", "bit", "75 MB", 1e18)
MASS = Dimension("mass", "kg", "3 kg", 1e6)
POWER = Dimension("power", "W", "100 W", 1e9)
FORCE = Dimension("force", "N", "20 N", 1e9)
FREQUENCY = Dimension("bandwidth", "Hz", "100 kHz", 1e12)
CARRIER_FREQUENCY = Dimension("frequency", "Hz", "2 GHz", 1e12)
DENSITY = Dimension("density", "kg/m^3", "1.225 kg/m^3", 1e4)
AREA = Dimension("area", "m^2", "0.5 m^2", 1e6)
PARASITIC_DRAG = Dimension("parasitic drag coefficient C1", "kg/m", "9.26e-4 kg/m", 1e6)
INDUCED_DRAG = Dimension("induced drag coefficient C2", "kg*m^3/s^4", "2250 kg*m^3/s^4", 1e12)
ANGLE = Dimension("angle", "radian", "90 deg", 1e6)
DIMENSIONLESS = Dimension("dimensionless number", "dimensionless", "1.5", 1e6)
DECIBEL = Dimension("level in decibels", "dB", "2 dB", 1e3)


def format_data(bits: float, decimals: int = 2) -> str:
    """``6e8`` -> ``"75.00 MB"`` (decimal megabytes, as in the paper)."""
    return f"{bits / BITS_PER_MB:.{decimals}f} MB"


def distinct_digits(*amounts_bits: float) -> int:
    """The fewest decimals (2 to 9) at which :func:`format_data` tells ``amounts_bits`` apart,
    so that a demand and a limit never print as the same number."""
    for decimals in range(2, 10):
        if len({format_data(bits, decimals) for bits in amounts_bits}) == len(set(amounts_bits)):
            return decimals
    return 9


def distinct_significant_digits(*values: float, least: int = 4) -> int:
    """The fewest significant digits (``least`` to 17) at which ``values`` print apart (``:.{n}g``), so that
    a message comparing two numbers never shows them equal."""
    for digits in range(least, 18):
        if len({f"{value:.{digits}g}" for value in values}) == len(set(values)):
            return digits
    return 17


def distinct_decimals(*values: float, least: int = 2) -> int:
    """The fewest decimals (``least`` to 12) at which ``values`` print apart (``:.{n}f``)."""
    for decimals in range(least, 13):
        if len({f"{value:.{decimals}f}" for value in values}) == len(set(values)):
            return decimals
    return 12


def format_speed(speed_mps: float) -> str:
    """``18.0556`` -> ``"65 km/h"``."""
    return f"{speed_mps * KMH_PER_MPS:.4g} km/h"


def format_duration(seconds: float) -> str:
    """``1200`` -> ``"20 min"``; ``360000`` -> ``"100 h"``."""
    return f"{seconds / 3600:.4g} h" if seconds >= 7200 else f"{seconds / 60:.4g} min"


ENERGY_UNITS = (("J", 1.0), ("kJ", 1e3), ("MJ", 1e6))
"""The units a column of energies can read in, with their size [J]."""
ROUND_OFF_J = 1e-6
"""Energies below this magnitude [J] are round-off of zero and print as 0."""
_MOST_DECIMALS = 6
"""Past this many decimals a number prints in scientific notation."""


def energy_unit(values_J: Iterable[float | None], default: str = "kJ") -> tuple[str, float]:
    """The unit a column of energies reads in, chosen by its largest magnitude: J below 1 kJ, kJ
    below 1 MJ, MJ from there on; ``default`` for a column with nothing but zeros and gaps.

    Parameters
    ----------
    values_J
        The column's energies [J]; None and non-finite values are gaps.
    default
        The unit of a column without a nonzero energy (one of :data:`ENERGY_UNITS`).

    Returns
    -------
    unit, factor
        The unit's symbol and its size [J] (divide an energy by it).
    """
    largest = max((abs(value) for value in values_J if value is not None and math.isfinite(value)), default=0.0)
    if largest < ROUND_OFF_J:
        return next((unit, factor) for unit, factor in ENERGY_UNITS if unit == default)
    return next((unit, factor) for unit, factor in reversed(ENERGY_UNITS) if largest >= factor or unit == "J")


def readable(value: float, decimals: int = 3, digits: int = 3) -> str:
    """``value`` with ``decimals`` decimals, or more where it takes them to show ``digits``
    significant digits (``0.00036`` with 3 decimals is ``"0.000360"``, not ``"0.000"``); in
    scientific notation past six decimals.

    Parameters
    ----------
    value
        The number, in the unit of its column.
    decimals
        The decimals every value gets at least.
    digits
        The significant digits a small nonzero value keeps.
    """
    if value == 0 or not math.isfinite(value):
        return f"{value:.{decimals}f}"
    places = max(decimals, digits - 1 - math.floor(math.log10(abs(value))))
    return f"{value:.{places}f}" if places <= _MOST_DECIMALS else f"{value:.{digits - 1}e}"


def energy_column(values_J: Sequence[float | None], decimals: int = 3, digits: int = 3, default: str = "kJ",
                  missing: str = "") -> tuple[str, list[str]]:
    """A table column of energies in the unit they read in (:func:`energy_unit`), each value
    :func:`readable`; round-off below :data:`ROUND_OFF_J` prints as 0.

    Parameters
    ----------
    values_J
        The energies [J]; None for a cell without one.
    decimals, digits
        As for :func:`readable`.
    default
        The unit of a column of zeros.
    missing
        The text of a cell without an energy.

    Returns
    -------
    unit, cells
        The unit's symbol, for the column's header, and one text per value.
    """
    unit, factor = energy_unit(values_J, default)
    return unit, [missing if value is None else readable((value if abs(value) >= ROUND_OFF_J else 0.0) / factor,
                                                         decimals, digits) for value in values_J]


def format_energy(energy_J: float, digits: int = 5) -> str:
    """One energy in the unit it reads in, with ``digits`` significant digits: ``309572.2`` ->
    ``"309.57 kJ"``, ``0.36`` -> ``"0.36 J"``."""
    unit, factor = energy_unit([energy_J], "J")
    value = energy_J / factor if abs(energy_J) >= ROUND_OFF_J else 0.0
    return f"{value:.{digits}g} {unit}"
