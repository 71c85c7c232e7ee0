"""A sweep file: its schema, loading and validation, and the axes and points it expands to.

:func:`load_sweep` validates every point before anything runs, each key alone first
so that an error names the key that caused it. A point's key is a hash of its
resolved scenario (SI, so "10 MB" and "80 Mbit" are one point); two points that are
the same scenario are an error.
"""

from __future__ import annotations

import hashlib
import itertools
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from aerocomm_cli.errors import ScenarioError
from aerocomm_cli.scenario import apply_settings, read_yaml_mapping, scenario_from_dict, validation_error
from aerocomm_cli.units import registry, split_number_unit


MAX_POINTS = 100_000

RESULT_COLUMNS = (
    "status", "method", "certified_global", "total_energy_kJ", "transmit_energy_kJ", "propulsion_energy_kJ",
    "data_MB", "delivered_MB", "iterations", "solve_time_s", "message",
)
"""Columns after the swept values; energies in kJ and data in MB, as in the paper."""


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)


class Range(_Model):
    """``steps`` evenly spaced values from ``from`` to ``to``, in the unit of ``from``."""

    start: float | str = Field(alias="from")
    stop: float | str = Field(alias="to")
    steps: int = Field(ge=1, le=MAX_POINTS)


COMPARED_POLICIES = ("cruise-waterfill", "cruise-constant-power", "cruise-full-power", "orthogonal", "no-relaying")
"""The baselines of :mod:`aerocomm_cli.compare`, in its order."""
COMPARE_COLUMNS = tuple(f"{policy}_{what}" for policy in COMPARED_POLICIES
                        for what in ("feasible", "saves_transmit", "saves_total"))
"""Columns after :data:`RESULT_COLUMNS` with ``outputs: {compare: true}``: per baseline, whether it delivers
the data, and what the optimum saves against it (fractions of its energy); empty where it does not apply."""


class Outputs(_Model):
    solutions: bool = Field(False, description="also keep every point's solution.h5")
    compare: bool = Field(False, description="also compare each point with today's policies (aerocomm compare): "
                                             "the optimum's savings per policy as columns, and sweep_savings.png")


class SweepFile(_Model):
    name: str | None = None
    description: str = ""
    base: str = Field(min_length=1, description="base scenario, relative to the sweep file")
    set: dict[str, Any] = Field(default_factory=dict, description="overrides applied to every point")
    vary: dict[str, Any] = Field(min_length=1, description="key path -> {from, to, steps} or a list of values")
    mode: Literal["grid", "zip"] = "grid"
    outputs: Outputs = Outputs()


@dataclass(frozen=True)
class Axis:
    """One swept key: its values as written (for the CSV) and as set on the scenario."""

    key: str
    unit: str
    shown: tuple[Any, ...]
    values: tuple[Any, ...]

    @property
    def column(self) -> str:
        return f"{self.key} [{self.unit}]" if self.unit else self.key


@dataclass(frozen=True)
class Point:
    """One scenario of the sweep."""

    index: int
    key: str
    settings: tuple[tuple[str, Any], ...]
    shown: tuple[Any, ...]


@dataclass(frozen=True)
class Sweep:
    """A validated sweep: its base scenario, axes and points."""

    name: str
    source: str
    base_source: str
    base_raw: dict[str, Any]
    axes: tuple[Axis, ...]
    points: tuple[Point, ...]
    keep_solutions: bool
    compare: bool = False

    @property
    def columns(self) -> tuple[str, ...]:
        return (("point", "key") + tuple(axis.column for axis in self.axes) + RESULT_COLUMNS
                + (COMPARE_COLUMNS if self.compare else ()))


def load_sweep(path: str | Path) -> Sweep:
    """Read and validate a sweep file, and every point it expands to.

    ``base`` is read relative to the sweep file; ``set`` overrides apply to every point.

    Raises
    ------
    ScenarioError
        With the key path (``vary.nodes.U1.data.to``) for a malformed file, an
        unknown or mistyped key path, a wrong unit or an empty range.
    """
    path = Path(path)
    source = str(path)
    raw = read_yaml_mapping(path)
    if "base" not in raw and "nodes" in raw:
        raise ScenarioError("", "this is a scenario, not a sweep file (a sweep file has base and vary): "
                            "solve it with aerocomm solve", source)
    try:
        spec = SweepFile.model_validate(raw)
    except ValidationError as error:
        first = error.errors()[0]
        wrapped = validation_error(error, raw, source)
        if first["type"] == "extra_forbidden":
            key_path = ".".join(str(part) for part in first["loc"])
            wrapped = ScenarioError(key_path, f"unknown key (expected one of: "
                                    f"{', '.join(_keys_at(SweepFile, first['loc'][:-1]))})", source)
        raise wrapped from None
    base_path = (path.parent / spec.base).resolve()
    if not base_path.is_file():
        raise ScenarioError("base", f"no such scenario file {base_path}", source)
    base_raw = read_yaml_mapping(base_path)
    if spec.set:
        _validate(base_raw, tuple(spec.set.items()), str(base_path), source, "set")
        base_raw = apply_settings(base_raw, list(spec.set.items()), str(base_path), setting_source=source)
    axes = tuple(_axis(key, _values_spec(key, value, source), base_raw, str(base_path), source)
                 for key, value in spec.vary.items())
    if spec.mode == "zip" and len({len(axis.values) for axis in axes}) > 1:
        lengths = ", ".join(f"{axis.key}: {len(axis.values)}" for axis in axes)
        raise ScenarioError("vary", f"mode zip needs as many values for every key, got {lengths}", source)
    combos = (zip(*(range(len(a.values)) for a in axes)) if spec.mode == "zip"
              else itertools.product(*(range(len(a.values)) for a in axes)))
    combos = list(itertools.islice(combos, MAX_POINTS + 1))
    if len(combos) > MAX_POINTS:
        raise ScenarioError("vary", f"expands to more than {MAX_POINTS} points", source)
    for axis in axes:  # each key alone first, so an error names the key that caused it
        for value in (axis.values[0], axis.values[-1]):
            _validate(base_raw, ((axis.key, value),), str(base_path), source, f"vary.{axis.key}")
    points: list[Point] = []
    seen: dict[str, Point] = {}
    for index, combo in enumerate(combos):
        settings = tuple((axis.key, axis.values[i]) for axis, i in zip(axes, combo, strict=True))
        shown = tuple(axis.shown[i] for axis, i in zip(axes, combo, strict=True))
        where = "vary (point " + ", ".join(f"{axis.key}={value}" for axis, value in zip(axes, shown, strict=True)) + ")"
        scenario = _validate(base_raw, settings, str(base_path), source, where)
        digest = hashlib.sha256(json.dumps(scenario.model_dump(mode="json"), sort_keys=True).encode()).hexdigest()
        twin = seen.get(digest[:16])
        if twin is not None:
            raise ScenarioError("vary", f"points {twin.index} and {index} are the same scenario "
                                f"({', '.join(map(str, twin.shown))} and {', '.join(map(str, shown))}): "
                                "remove the repeated value", source)
        points.append(Point(index, digest[:16], settings, shown))
        seen[digest[:16]] = points[-1]
    return Sweep(spec.name or path.stem, source, str(base_path), base_raw, axes, tuple(points),
                 spec.outputs.solutions, spec.outputs.compare)


def _keys_at(model: type[BaseModel], location: tuple) -> tuple[str, ...]:
    """The keys a sweep file allows at ``location`` (a pydantic location inside ``model``)."""
    for part in location:
        annotation = model.model_fields[str(part)].annotation
        if not (isinstance(annotation, type) and issubclass(annotation, BaseModel)):
            return ()
        model = annotation
    return tuple(field.alias or name for name, field in model.model_fields.items())


def _validate(base_raw, settings, base_source: str, source: str, where: str):
    try:
        effective = apply_settings(base_raw, list(settings), base_source, setting_source=source)
        return scenario_from_dict(effective, source=base_source, default_name=Path(base_source).stem)
    except ScenarioError as error:
        detail = f"{error.key_path}: {error.message}" if error.key_path else error.message
        raise ScenarioError(where, detail, source) from None


def _values_spec(key: str, value: Any, source: str) -> Range | list[Any]:
    """A ``vary`` entry as a :class:`Range` or a non-empty list."""
    where = f"vary.{key}"
    if isinstance(value, list):
        if not value:
            raise ScenarioError(where, "an empty list of values: give at least one", source)
        return value
    if isinstance(value, dict):
        try:
            return Range.model_validate(value)
        except ValidationError as error:
            first = min(error.errors(), key=lambda err: err["type"] != "extra_forbidden")
            field = ".".join(str(part) for part in first["loc"])
            message = first["msg"].removeprefix("Value error, ")
            if first["type"] == "extra_forbidden":
                message = "unknown key (expected from, to, steps)"
            raise ScenarioError(f"{where}.{field}", message, source) from None
    raise ScenarioError(where, f"expected {{from, to, steps}} or a list of values, got {value!r}", source)


def _axis(key: str, spec: Range | list[Any], base_raw, base_source: str, source: str) -> Axis:
    where = f"vary.{key}"
    first = spec.start if isinstance(spec, Range) else spec[0]
    _validate(base_raw, ((key, first),), base_source, source, where)  # the field accepts this kind of value
    if isinstance(spec, Range):
        start, unit = _number_and_unit(spec.start, f"{where}.from", source)
        stop = _in_unit(spec.stop, unit, f"{where}.to", source)
        count = spec.steps
        if count == 1 and stop != start:
            raise ScenarioError(f"{where}.steps", "1 step gives only 'from', never 'to': use at least 2 steps, "
                                "or a list of one value", source)
        numbers = [start + (stop - start) * i / (count - 1) for i in range(count)] if count > 1 else [start]
        numbers = [float(f"{number:.12g}") for number in numbers]
        return Axis(key, unit, tuple(numbers), tuple(f"{number!r} {unit}".strip() for number in numbers))
    first = spec[0]
    if all(isinstance(item, (int, float, str)) and not isinstance(item, bool) for item in spec):
        try:
            _, unit = _number_and_unit(first, f"{where}[0]", source)
            shown = tuple(_in_unit(item, unit, f"{where}[{i}]", source) for i, item in enumerate(spec))
            return Axis(key, unit, shown, tuple(spec))
        except ScenarioError:
            pass
    shown = tuple(item if isinstance(item, (int, float, str)) else _flow_yaml(item) for item in spec)
    return Axis(key, "", shown, tuple(spec))


def _flow_yaml(value: Any) -> str:
    return yaml.safe_dump(value, default_flow_style=True, sort_keys=False).strip().removesuffix("...").strip()


def _number_and_unit(value: float | str, where: str, source: str) -> tuple[float, str]:
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return float(value), ""
    split = split_number_unit(str(value))
    if split is None:
        raise ScenarioError(where, f"expected a number with an optional unit, like '10 MB', got {value!r}", source)
    number, unit = split
    if unit:
        try:
            registry().Quantity(1.0, unit)
        except Exception:  # noqa: BLE001 - pint raises several kinds for unknown units
            raise ScenarioError(where, f"unknown unit {unit!r}", source) from None
    return number, unit


def _in_unit(value: float | str, unit: str, where: str, source: str) -> float:
    number, own = _number_and_unit(value, where, source)
    if own == unit:
        return number
    if not own or not unit:
        raise ScenarioError(where, f"expected a value in {unit or 'SI (no unit)'}, like the first one, got {value!r}",
                            source)
    try:
        return float(registry().Quantity(number, own).to(unit).magnitude)
    except Exception:  # noqa: BLE001
        raise ScenarioError(where, f"{value!r} cannot be converted to {unit}", source) from None
