"""Batch parameter sweeps: grids of overrides, solved in parallel, resumable.

A sweep file names a base scenario and the keys to vary::

    base: ../paper_single_node.yaml        # relative to the sweep file
    vary:
      nodes.U1.data: {from: 10 MB, to: 78 MB, steps: 18}
      nodes.U1.speed.max: [80 km/h, 100 km/h, 120 km/h]
    mode: grid                             # grid (every combination) or zip
    outputs: {solutions: false}            # also keep every point's solution.h5

Every point is validated before anything runs. Points are keyed by a hash of
their resolved scenario (SI, so "10 MB" and "80 Mbit" are one point). Each
finished point is appended to ``sweep.csv`` as one line in one write, so a
killed sweep loses no finished point, and a re-run skips the points already in
the file. Infeasible and failed points are rows too.
"""

from __future__ import annotations

import csv
import fcntl
import hashlib
import io
import itertools
import json
import os
import time
import traceback
from collections.abc import Callable, Iterable, Iterator
from contextlib import ExitStack, contextmanager
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from aerocomm_cli import hdf5, methods
from aerocomm_cli.errors import AerocommError, InfeasibleError, OutputError, ScenarioError
from aerocomm_cli.files import atomic_path, folder_name, make_folder
from aerocomm_cli.plots import write_sweep_figure
from aerocomm_cli.problem import build_problem
from aerocomm_cli.scenario import apply_settings, read_yaml_mapping, scenario_from_dict, validation_error
from aerocomm_cli.solution import Solution
from aerocomm_cli.units import BITS_PER_MB, split_number_unit, ureg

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


class Outputs(_Model):
    solutions: bool = Field(False, description="also keep every point's solution.h5")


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

    @property
    def columns(self) -> tuple[str, ...]:
        return ("point", "key") + tuple(axis.column for axis in self.axes) + RESULT_COLUMNS


# --------------------------------------------------------------------------- loading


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
                 spec.outputs.solutions)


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
            ureg.Quantity(1.0, unit)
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
        return float(ureg.Quantity(number, own).to(unit).magnitude)
    except Exception:  # noqa: BLE001
        raise ScenarioError(where, f"{value!r} cannot be converted to {unit}", source) from None


# --------------------------------------------------------------------------- one point (runs in a worker)

_WARM: dict[tuple, Solution] = {}
"""Per worker process: the last solution of each problem shape, to warm-start the next point."""


def solve_point(
    base_raw: dict[str, Any], base_source: str, settings: tuple[tuple[str, Any], ...], solution_path: str | None,
    warm_start: bool = True,
) -> dict[str, Any]:
    """Solve one sweep point; never raises for the point's own failure (it is a row)."""
    started = time.perf_counter()
    row: dict[str, Any] = {column: "" for column in RESULT_COLUMNS}
    try:
        effective = apply_settings(base_raw, list(settings), base_source)
        scenario = scenario_from_dict(effective, source=base_source, default_name=Path(base_source).stem)
        row["data_MB"] = _number(sum(node.data for node in scenario.nodes) / BITS_PER_MB)
        problem = build_problem(scenario)
        shape = methods.shape(problem)
        solution = methods.solve(problem, warm_start=_WARM.get(shape) if warm_start else None)
        if solution.status == "optimal":  # a failed result is no start for a neighbour
            _WARM[shape] = solution
        if solution_path is not None:
            hdf5.write_solution(solution_path, solution, yaml.safe_dump(effective, sort_keys=False))
        row.update(
            status=solution.status, message="; ".join(solution.failures), method=solution.method, certified_global=solution.certified_global,
            total_energy_kJ=_number(solution.total_J / 1e3), transmit_energy_kJ=_number(solution.transmit_J / 1e3),
            propulsion_energy_kJ=_number(solution.propulsion_J / 1e3),
            delivered_MB=_number(sum(node.delivered_bits for node in solution.nodes) / BITS_PER_MB),
            iterations=solution.stats.iterations,
        )
    except InfeasibleError as error:
        row.update(status="infeasible", message=str(error))
    except AerocommError as error:
        row.update(status="failed", message=str(error))
    except Exception as error:  # noqa: BLE001 - a bug in one point must not stop the sweep
        row.update(status="failed", message=f"internal error: {type(error).__name__}: {error}; "
                   + traceback.format_exc(limit=1).strip().splitlines()[-1])
    row["solve_time_s"] = round(time.perf_counter() - started, 4)
    return row


def _number(value: float) -> float:
    """Ten significant digits: beyond any solver tolerance, and identical across executors."""
    return float(f"{value:.10g}")


# --------------------------------------------------------------------------- running


@dataclass
class Progress:
    """Counts reported to the caller after every finished point."""

    total: int
    skipped: int = 0
    done: int = 0
    infeasible: int = 0
    failed: int = 0


def run_sweep(
    sweep: Sweep,
    output: str | Path,
    *,
    jobs: int | None = None,
    executor: Literal["local", "dask"] = "local",
    address: str | None = None,
    force: bool = False,
    warm_start: bool = True,
    on_progress: Callable[[Progress], None] | None = None,
) -> Path:
    """Solve every point not yet in ``output/<name>/sweep.csv``; returns the sweep's folder.

    Parameters
    ----------
    jobs
        Worker processes (default: the CPU count); 1 solves in this process.
    executor
        ``local`` (a process pool) or ``dask`` (``address`` of a running scheduler,
        or a local cluster of ``jobs`` workers when None).
    force
        Forget earlier rows and solve every point again.
    """
    with ExitStack() as stack:
        client = stack.enter_context(_dask(address, jobs)) if executor == "dask" else None  # before any write
        folder = make_folder(Path(output) / folder_name(sweep.name))
        with _only_writer(folder):
            _run(sweep, folder, client, jobs, force, warm_start, on_progress)
    return folder


def _run(sweep: Sweep, folder: Path, client, jobs: int | None, force: bool, warm_start: bool,
         on_progress: Callable[[Progress], None] | None) -> None:
    table = folder / "sweep.csv"
    done = set() if force else _finished_keys(table, sweep)
    if force or not table.exists():
        with atomic_path(table) as temporary:
            temporary.write_text(_csv_line(sweep.columns), encoding="utf-8")
    # A point with a row but without the solution file asked for (outputs.solutions switched on
    # after it ran) is solved again for its file; its row stays the one it has.
    solved = {row["key"] for row in read_rows(table) if row["method"]} if sweep.keep_solutions else set()
    unfiled = {point.key for point in sweep.points if point.key in done and point.key in solved
               and not Path(_task(sweep, folder, point)[3]).exists()}
    pending = [point for point in sweep.points if point.key not in done or point.key in unfiled]
    progress = Progress(total=len(sweep.points), skipped=len(sweep.points) - len(pending))
    if on_progress:
        on_progress(progress)

    def record(point: Point, row: dict[str, Any]) -> None:
        values = {"point": point.index, "key": point.key, **dict(zip((a.column for a in sweep.axes), point.shown,
                                                                     strict=True)), **row}
        if point.key not in unfiled:
            _append(table, _csv_line([values[column] for column in sweep.columns]))
        progress.done += 1
        progress.infeasible += row["status"] == "infeasible"
        progress.failed += row["status"] == "failed"
        if on_progress:
            on_progress(progress)

    tasks = [(point, _task(sweep, folder, point)) for point in pending]
    workers = jobs or os.cpu_count() or 1
    if client is not None:
        _run_dask(tasks, record, client, warm_start)
    elif workers == 1 or len(tasks) <= 1:
        for point, arguments in tasks:
            record(point, solve_point(*arguments, warm_start=warm_start))
    else:
        _run_pool(tasks, record, workers, warm_start)
    write_sweep_figure(sweep.axes, read_rows(table), folder / "sweep.png")


@contextmanager
def _only_writer(folder: Path) -> Iterator[None]:
    """Hold an exclusive lock on ``folder`` for the run: two runs of one sweep would solve every point twice.

    Raises
    ------
    OutputError
        If another run holds it.
    """
    with open(folder / ".lock", "a+b") as lock:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise OutputError(f"another sweep is writing to {folder}: wait for it, or use another --output") from None
        try:
            yield
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


def _task(sweep: Sweep, folder: Path, point: Point) -> tuple:
    solution = str(folder / "points" / point.key / "solution.h5") if sweep.keep_solutions else None
    return (sweep.base_raw, sweep.base_source, point.settings, solution)


def _run_pool(tasks, record, workers: int, warm_start: bool) -> None:
    """A process pool. A worker that dies breaks the pool for every point in flight, so
    those points are re-run one at a time, each in a fresh process: only a point that
    kills its process again is recorded as failed, and the others are unaffected."""
    broken = []
    with ProcessPoolExecutor(max_workers=workers) as pool:
        futures = {pool.submit(solve_point, *arguments, warm_start=warm_start): (point, arguments)
                   for point, arguments in tasks}
        for future in as_completed(futures):
            point, arguments = futures[future]
            try:
                record(point, future.result())
            except BrokenProcessPool:
                broken.append((point, arguments))
    for point, arguments in broken:
        with ProcessPoolExecutor(max_workers=1) as alone:
            try:
                record(point, alone.submit(solve_point, *arguments, warm_start=False).result())
            except BrokenProcessPool:
                record(point, {**{column: "" for column in RESULT_COLUMNS}, "status": "failed",
                               "message": "the worker process died solving this point"})


_DASK_CONNECT_TIMEOUT_S = 10


@contextmanager
def _dask(address: str | None, jobs: int | None) -> Iterator[Any]:
    """A Dask client: of the scheduler at ``address``, or of a local cluster of ``jobs`` workers.

    Raises
    ------
    ScenarioError
        If dask is not installed, or the scheduler cannot be reached (``--address``).
    """
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise ScenarioError("--executor", "dask needs the optional extra: pip install 'aerocomm_cli[dask]'") from None
    if address is None:
        with LocalCluster(n_workers=jobs or os.cpu_count() or 1, threads_per_worker=1, processes=True,
                          dashboard_address=None) as cluster, Client(cluster) as client:
            yield client
        return
    try:
        client = Client(address, timeout=_DASK_CONNECT_TIMEOUT_S)
    except (OSError, TimeoutError, ValueError) as error:
        raise ScenarioError("--address", f"cannot reach a Dask scheduler at {address} within "
                            f"{_DASK_CONNECT_TIMEOUT_S} s ({type(error).__name__}: {error})") from None
    with client:
        yield client


def _run_dask(tasks, record, client, warm_start: bool) -> None:
    from dask.distributed import as_completed as dask_completed

    futures = {client.submit(solve_point, *arguments, warm_start=warm_start, pure=False): point
               for point, arguments in tasks}
    for future in dask_completed(futures):
        record(futures[future], future.result())


def _csv_line(values: Iterable[Any]) -> str:
    buffer = io.StringIO()
    csv.writer(buffer, lineterminator="\n").writerow(values)
    return buffer.getvalue()


def _append(table: Path, line: str) -> None:
    """Append one whole line in one write (O_APPEND), flushed to disk: a kill loses no finished row."""
    descriptor = os.open(table, os.O_WRONLY | os.O_APPEND)
    try:
        os.write(descriptor, line.encode("utf-8"))
        os.fsync(descriptor)
    finally:
        os.close(descriptor)


def _finished_keys(table: Path, sweep: Sweep) -> set[str]:
    """Keys already in ``table``; a torn last line (a kill mid-write) is dropped.

    Raises
    ------
    ScenarioError
        If the table holds points that are not in this sweep (its definition changed).
    """
    columns = sweep.columns
    if not table.exists():
        return set()
    text = table.read_text(encoding="utf-8")
    if text and not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]
        with atomic_path(table) as temporary:
            temporary.write_text(text, encoding="utf-8")
    rows = list(csv.reader(io.StringIO(text)))
    if not rows or tuple(rows[0]) != columns:
        raise ScenarioError("", f"{table} was written by a different sweep definition; use --force", None)
    keys = {row[1] for row in rows[1:] if len(row) == len(columns)}
    stale = keys - {point.key for point in sweep.points}
    if stale:
        raise ScenarioError("", f"{table} holds {len(stale)} points that are not in this sweep (its definition "
                            "changed); use --force to start over", sweep.source)
    return keys


def read_rows(table: str | Path) -> list[dict[str, str]]:
    """The rows of a ``sweep.csv``."""
    with open(table, encoding="utf-8", newline="") as handle:
        return list(csv.DictReader(handle))
