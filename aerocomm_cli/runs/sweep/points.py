"""A sweep file: loading and validation, and the axes and points it expands to (its schema is
:mod:`aerocomm_cli.runs.sweep.schema`).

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
from typing import Any

import yaml
from pydantic import BaseModel, ValidationError

from aerocomm_cli.errors import ScenarioError
from aerocomm_cli.scenario import apply_settings, read_yaml_mapping, scenario_from_dict, validation_error
from aerocomm_cli.runs.sweep.schema import MAX_POINTS, Range, SweepFile
from aerocomm_cli.core.units import registry, split_number_unit

OUTCOME_COLUMNS = ("status", "method", "certified_global")
"""A point's outcome, as text: ``optimal``, ``infeasible`` or ``failed``; the method; ``True`` or ``False``."""
ENERGY_COLUMNS = ("total_energy [kJ]", "transmit_energy [kJ]", "propulsion_energy [kJ]")
"""All nodes' energies [kJ], as in the paper."""
NODE_ENERGY_COLUMNS = ("transmit_energy [kJ]", "propulsion_energy [kJ]")
"""Per node of a network, after :data:`ENERGY_COLUMNS`, each prefixed with the node's id
(``U1.transmit_energy [kJ]``) [kJ]."""
RUN_COLUMNS = ("delivered_data [MB]", "iterations", "solve_time [s]", "message")
"""What reached the access points [MB], the engine's iterations, the point's wall time [s], and why a
point is infeasible or failed (text)."""
RESULT_COLUMNS = OUTCOME_COLUMNS + ENERGY_COLUMNS + RUN_COLUMNS
"""The columns after the swept values of every sweep (per-node energies and the comparison aside).

Every column but ``key``, the outcome, ``message``, a swept key's text values and ``<policy>_feasible``
holds numbers, with its unit in the header as ``name [unit]``; a point that has no value leaves the cell
empty (``NaN`` for ``pandas.read_csv``), and ``message`` says why."""


COMPARED_POLICIES = ("cruise-waterfill", "cruise-constant-power", "cruise-full-power", "orthogonal", "no-relaying",
                     "fly-hover-communicate")
"""The baselines of :mod:`aerocomm_cli.analysis.compare`, in its order but for ``fly-hover-communicate``, which
came later and is last, so that the columns before it keep their places."""
COMPARE_COLUMNS = tuple(f"{policy}_{what}" for policy in COMPARED_POLICIES
                        for what in ("feasible", "saves_transmit", "saves_total"))
"""Columns after :data:`RESULT_COLUMNS` with ``outputs: {compare: true}``: per baseline, whether it delivers
the data, and what the optimum saves against it (fractions of its energy); empty where it does not apply."""


QUANTITY_NAMES = {
    "data": "data load", "speed": "speed", "speed.min": "minimum speed", "speed.max": "maximum speed",
    "initial_speed": "initial speed", "final_speed": "final speed", "altitude": "altitude",
    "lateral": "lateral offset", "mass": "mass", "max_power": "maximum transmit power", "buffer": "buffer capacity",
    "drag.parasitic": "parasitic drag C1", "drag.induced": "induced drag C2",
    "rotor.profile_power": "rotor profile power P0", "rotor.induced_power": "rotor induced power Pi",
    "rotor.tip_speed": "rotor tip speed", "rotor.induced_velocity": "rotor induced velocity v0", "thrust.min": "minimum thrust",
    "thrust.max": "maximum thrust", "horizon": "horizon", "radio.noise_power": "noise power",
    "radio.bandwidth": "bandwidth", "radio.antenna_gain": "antenna gain",
    "radio.path_loss_exponent": "path-loss exponent", "radio.channel.carrier_frequency": "carrier frequency",
    "radio.channel.environment": "environment", "radio.fading.rician_k": "Rician K", "radio.fading.outage": "outage",
    "solver.intervals": "intervals", "solver.method": "method",
}
"""What a swept key is, in words, by its key path below ``nodes.<id>`` (or from the top); any other key
is named by its last parts."""


def quantity_name(key: str, node_ids: tuple[str, ...] = ()) -> str:
    """A swept key path in words: ``nodes.U1.data`` is "data load", "U1 data load" when ``node_ids``
    (the sweep's nodes) name more than one node; ``node_defaults.data`` is "data load (every node)"."""
    parts = key.split(".")
    node = None
    if parts[0] == "nodes" and len(parts) >= 3:
        node, parts = parts[1], parts[2:]
        if node.isdigit() and int(node) < len(node_ids):
            node = node_ids[int(node)]
    elif parts[0] == "node_defaults" and len(parts) >= 2:
        parts, node = parts[1:], ""
    name = QUANTITY_NAMES.get(".".join(parts)) or " ".join(parts).replace("_", " ")
    if node == "":
        return f"{name} (every node)"
    return f"{node} {name}" if node is not None and len(node_ids) > 1 else name


@dataclass(frozen=True)
class Axis:
    """One swept key: its values as written, as set on the scenario, and as cells of ``sweep.csv``.

    Attributes
    ----------
    key
        The dotted key path (``nodes.U1.data``).
    unit
        The unit of the numbers in :attr:`shown` ("" for none, or for values that are not numbers).
    shown
        Each value as the points table shows it: a number in :attr:`unit`, or text (a mapping as flow YAML).
    values
        Each value as set on the scenario.
    subkeys
        The key below :attr:`key` of each of its columns: ``("",)`` for one column, ``("min", "max")`` for
        values that are mappings of numbers (``{min: 30 km/h, max: 100 km/h}``).
    units
        The unit of each column ("" for plain numbers and text).
    cells
        For each value, its cells in :attr:`columns`: numbers in :attr:`units`, or one text.
    numeric
        Whether the cells are numbers.
    """

    key: str
    unit: str
    shown: tuple[Any, ...]
    values: tuple[Any, ...]
    subkeys: tuple[str, ...]
    units: tuple[str, ...]
    cells: tuple[tuple[Any, ...], ...]
    numeric: bool

    @property
    def column(self) -> str:
        """The key with its unit, as the points table heads it (``nodes.U1.data [MB]``)."""
        return f"{self.key} [{self.unit}]" if self.unit else self.key

    @property
    def columns(self) -> tuple[str, ...]:
        """Its columns in ``sweep.csv``: ``<key> [<unit>]``, or ``<key>.<subkey> [<unit>]`` per number of a
        mapping (``nodes.U1.speed.min [km/h]``); no unit in brackets for plain numbers and text."""
        return tuple((f"{self.key}.{subkey}" if subkey else self.key) + (f" [{unit}]" if unit else "")
                     for subkey, unit in zip(self.subkeys, self.units, strict=True))

    def value_text(self, index: int) -> str:
        """The value at ``index`` for a legend or a tick: "40 MB", "30..100 km/h", "65 km/h", "dual"."""
        cells = self.cells[index]
        if not self.numeric:
            return str(cells[0])
        numbers = [f"{cell:g}" for cell in cells]
        if len(set(zip(numbers, self.units, strict=True))) == 1:  # one column, or one value for each (a fixed speed)
            return f"{numbers[0]} {self.units[0]}".strip()
        if self.subkeys == ("min", "max") and self.units[0] == self.units[1]:
            return f"{numbers[0]}..{numbers[1]} {self.units[0]}".strip()
        return ", ".join(f"{subkey} {number} {unit}".strip()
                         for subkey, number, unit in zip(self.subkeys, numbers, self.units, strict=True))


@dataclass(frozen=True)
class Point:
    """One scenario of the sweep: its index, key, settings, values as written, and the index of its value
    on each axis."""

    index: int
    key: str
    settings: tuple[tuple[str, Any], ...]
    shown: tuple[Any, ...]
    value_indices: tuple[int, ...]


@dataclass(frozen=True)
class Sweep:
    """A validated sweep: its base scenario, axes and points, and the ids of the nodes its points have."""

    name: str
    source: str
    base_source: str
    base_raw: dict[str, Any]
    axes: tuple[Axis, ...]
    points: tuple[Point, ...]
    keep_solutions: bool
    compare: bool = False
    node_ids: tuple[str, ...] = ()

    @property
    def node_columns(self) -> tuple[str, ...]:
        """Per-node energy columns (``U1.transmit_energy [kJ]``): for networks only (one node's are the totals)."""
        if len(self.node_ids) < 2:
            return ()
        return tuple(f"{node}.{column}" for node in self.node_ids for column in NODE_ENERGY_COLUMNS)

    @property
    def columns(self) -> tuple[str, ...]:
        """The header of ``sweep.csv``: it defines the sweep (a table with another header is not resumed)."""
        return (("point", "key") + tuple(column for axis in self.axes for column in axis.columns)
                + OUTCOME_COLUMNS + ENERGY_COLUMNS + self.node_columns + RUN_COLUMNS
                + (COMPARE_COLUMNS if self.compare else ()))

    def cells(self, point: Point) -> dict[str, Any]:
        """The swept columns of ``point`` and their cells."""
        return {column: cell for axis, index in zip(self.axes, point.value_indices, strict=True)
                for column, cell in zip(axis.columns, axis.cells[index], strict=True)}

    def value_label(self, axis: Axis, index: int) -> str:
        """An axis's value in words, for a legend: "speed 30..100 km/h", "data load 40 MB"."""
        return f"{self.axis_name(axis)} {axis.value_text(index)}"

    def axis_name(self, axis: Axis) -> str:
        """An axis in words: "data load", "maximum speed" ("U1 data load" in a network)."""
        return quantity_name(axis.key, self.node_ids)

    def axis_label(self, axis: Axis) -> str:
        """An axis in words with its unit, for a figure: "data load [MB]", "maximum speed [km/h]"."""
        name = self.axis_name(axis)
        return f"{name} [{axis.units[0]}]" if axis.numeric and len(axis.columns) == 1 and axis.units[0] else name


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
    columns = [column for axis in axes for column in axis.columns]
    repeated = sorted({column for column in columns if columns.count(column) > 1})
    if repeated:
        raise ScenarioError("vary", f"two keys set {', '.join(repeated)}: vary each value under one key only", source)
    points: list[Point] = []
    seen: dict[str, Point] = {}
    node_ids: dict[str, None] = {}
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
        points.append(Point(index, digest[:16], settings, shown, tuple(combo)))
        seen[digest[:16]] = points[-1]
        node_ids.update(dict.fromkeys(node.id for node in scenario.nodes))
    return Sweep(spec.name or path.stem, source, str(base_path), base_raw, axes, tuple(points),
                 spec.outputs.solutions, spec.outputs.compare, tuple(node_ids))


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
                message = "unknown key (expected from, to, steps, scale)"
            elif first["type"] in ("int_type", "int_parsing", "int_from_float"):
                message = f"expected a whole number of steps, like 10, got {first['input']!r}"
            elif first["type"] == "literal_error":
                message = f"expected linear or log, got {first['input']!r}"
            elif first["type"] == "greater_than_equal":
                message = f"expected at least 2 steps, got {first['input']!r}"
            elif first["type"] == "less_than_equal":
                message = f"expected at most {MAX_POINTS} steps (the most points of a sweep), got {first['input']!r}"
            raise ScenarioError(f"{where}.{field}", message, source) from None
    raise ScenarioError(where, f"expected {{from, to, steps}} or a list of values, got {value!r}", source)


def _axis(key: str, spec: Range | list[Any], base_raw, base_source: str, source: str) -> Axis:
    """The axis of ``vary.<key>``: numbers in the unit of the first value, mappings of numbers (one
    column per sub-key; a single value stands for each, as a fixed speed is ``min == max``), or text."""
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
        numbers = _range_numbers(start, stop, count, spec.scale, unit, where, source)
        return Axis(key, unit, tuple(numbers), tuple(f"{number!r} {unit}".strip() for number in numbers),
                    ("",), (unit,), tuple((number,) for number in numbers), True)
    if all(isinstance(item, (int, float, str)) and not isinstance(item, bool) for item in spec):
        try:
            _, unit = _number_and_unit(spec[0], f"{where}[0]", source)
            shown = tuple(item if isinstance(item, int) and not unit else _in_unit(item, unit, f"{where}[{i}]", source)
                          for i, item in enumerate(spec))
            return Axis(key, unit, shown, tuple(spec), ("",), (unit,), tuple((value,) for value in shown), True)
        except ScenarioError:
            pass
    shown = tuple(item if isinstance(item, (int, float, str)) else _flow_yaml(item) for item in spec)
    mapped = _mapping_cells(spec, where, source)
    if mapped is not None:
        subkeys, units, cells = mapped
        return Axis(key, "", shown, tuple(spec), subkeys, units, cells, True)
    return Axis(key, "", shown, tuple(spec), ("",), ("",), tuple((value,) for value in shown), False)


def _range_numbers(start: float, stop: float, count: int, scale: str, unit: str, where: str,
                   source: str) -> list[float]:
    """``count`` numbers from ``start`` to ``stop`` (both in ``unit``), evenly spaced (``linear``) or in a
    geometric progression (``log``: each the same factor times the one before), to 12 significant digits."""
    if count == 1:
        return [start]
    if scale == "log":
        if not (start > 0 and stop > 0):
            ends = " and ".join(f"{end:g} {unit}".rstrip() for end in (start, stop))
            raise ScenarioError(f"{where}.scale", f"log spacing needs from and to above 0, got {ends}: use scale "
                                "linear, or ends above 0", source)
        ratio = stop / start
        numbers = [start * ratio ** (i / (count - 1)) for i in range(count)]
    else:
        numbers = [start + (stop - start) * i / (count - 1) for i in range(count)]
    numbers[0], numbers[-1] = start, stop
    return [float(f"{number:.12g}") for number in numbers]


def _mapping_cells(spec: list[Any], where: str, source: str
                   ) -> tuple[tuple[str, ...], tuple[str, ...], tuple[tuple[float, ...], ...]] | None:
    """Sub-keys, their units and every value's numbers, for a list of mappings that all have the same
    numeric leaves (``{min: 30 km/h, max: 100 km/h}``), with perhaps single numbers among them (one for
    each leaf: a fixed speed ``65 km/h`` is ``min == max``); None for any other list."""
    leaves = [_leaves(item) for item in spec if isinstance(item, dict)]
    if not leaves or any(leaf is None or set(leaf) != set(leaves[0]) for leaf in leaves):
        return None
    subkeys = ("min", "max") if set(leaves[0]) == {"min", "max"} else tuple(leaves[0])
    try:
        units = tuple(_number_and_unit(leaves[0][subkey], f"{where}.{subkey}", source)[1] for subkey in subkeys)
        cells = []
        for i, item in enumerate(spec):
            if isinstance(item, dict):
                own = _leaves(item)
                cells.append(tuple(_in_unit(own[subkey], unit, f"{where}[{i}].{subkey}", source)
                                   for subkey, unit in zip(subkeys, units, strict=True)))
            elif isinstance(item, (int, float, str)) and not isinstance(item, bool):
                cells.append(tuple(_in_unit(item, unit, f"{where}[{i}]", source) for unit in units))
            else:
                return None
    except ScenarioError:
        return None
    return subkeys, units, tuple(cells)


def _leaves(mapping: dict[str, Any], prefix: str = "") -> dict[str, Any] | None:
    """The leaves of a nested mapping by dotted sub-key, if every leaf is a number or a string; else None."""
    leaves: dict[str, Any] = {}
    for name, value in mapping.items():
        if isinstance(value, dict):
            inner = _leaves(value, f"{prefix}{name}.")
            if inner is None:
                return None
            leaves.update(inner)
        elif isinstance(value, (int, float, str)) and not isinstance(value, bool):
            leaves[f"{prefix}{name}"] = value
        else:
            return None
    return leaves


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
