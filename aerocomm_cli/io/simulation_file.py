"""A simulation's files: ``simulation.h5`` (every run) and ``simulation.json`` (the aggregates), written and read.

``simulation.h5`` layout (every dataset with ``units`` and ``long_name`` attributes)::

    /                       attrs: aerocomm_version, format ("aerocomm-simulation"), format_version,
                                   scenario name, runs, seed, replan_every_s, estimator,
                                   measurement_noise_dB, world,
                                   policies, node_ids, link_names; the aggregates as JSON text (summary)
    /scenario_yaml          the effective scenario, as text
    /nominal/               the open-loop plan: time, nodes/<id>/{distance, speed, buffer, power},
                            links/<S->R>/{power, rate}
    /runs/<run>/<policy>/   time (n+1) [s]; nodes/<id>/{distance, speed, buffer} (n+1);
                            links/<S->R>/{power, rate} (n); attrs data_bits, delivered_bits,
                            transmit_J, propulsion_J, total_J, replans, infeasible_replans,
                            demand_over_capacity (clairvoyant); replan_latency (closed loop) [s];
                            links/<S->R>/measured_offset (n, closed loop with measured-gain) [dB]

``<run>`` is the run number, zero-padded to six digits; ``<policy>`` is ``open-loop``,
``closed-loop`` or ``clairvoyant``.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from aerocomm_cli import __version__
from aerocomm_cli.errors import ScenarioError
from aerocomm_cli.io.files import atomic_hdf5, write_json, write_scenario_record
from aerocomm_cli.analysis.simulation.world import POLICIES

if TYPE_CHECKING:
    from aerocomm_cli.analysis.simulation import SimulationResult

FORMAT = "aerocomm-simulation"
FORMAT_VERSION = 1

_NODE_ARRAYS = {
    "distance": ("m", "distance flown along the whole path"),
    "speed": ("m/s", "speed (speed[0] = initial speed; speed[k+1] is flown on step k)"),
    "buffer": ("bit", "data in the buffer"),
}
_LINK_ARRAYS = {
    "power": ("W", "transmit power on the link"),
    "rate": ("bit/s", "rate the true channel carried on the link"),
}



def write_files(result: SimulationResult, folder: Path) -> list[Path]:
    """Write ``simulation.h5``, ``simulation.json`` and ``scenario.yaml`` into ``folder``; returns the
    paths of the first two.

    ``folder`` is the temporary folder of :func:`aerocomm_cli.io.files.atomic_folder` that
    :meth:`aerocomm_cli.runs.simulation.SimulationResult.save` opens and draws the figures into.

    Raises
    ------
    OutputError
        If any of them cannot be written.
    """
    summary = result.summary()
    written = [write_hdf5(result, folder / "simulation.h5", summary)]
    write_json(folder / "simulation.json", summary)
    written.append(folder / "simulation.json")
    if result.scenario_yaml:
        write_scenario_record(folder, result.scenario_yaml)
    return written


def write_hdf5(result: SimulationResult, target: Path, summary: dict[str, Any]) -> Path:
    """Write every run's flights to ``target``, built in memory and written atomically
    (:func:`aerocomm_cli.io.files.atomic_hdf5`)."""
    nominal = result.nominal
    with atomic_hdf5(target) as handle:
        handle.attrs.update({
            "aerocomm_version": __version__, "format": FORMAT, "format_version": FORMAT_VERSION,
            "scenario": result.scenario_name, "runs": len(result.runs), "seed": result.simulation.seed,
            "replan_every_s": result.simulation.replan_every, "estimator": result.simulation.estimator,
            "measurement_noise_dB": result.simulation.measurement_noise,
            "world": summary["world"], "policies": json.dumps(list(POLICIES)),
            "node_ids": json.dumps([node.id for node in nominal.nodes]),
            "link_names": json.dumps([link.name for link in nominal.links]),
            "summary": json.dumps(summary),
        })
        handle.create_dataset("scenario_yaml", data=result.scenario_yaml)
        group = handle.create_group("nominal")
        _dataset(group, "time", nominal.time_s, "s", "grid points of the plan")
        for node in nominal.nodes:
            node_group = group.create_group(f"nodes/{node.id}")
            _dataset(node_group, "distance", node.distance_m, *_NODE_ARRAYS["distance"])
            _dataset(node_group, "speed", node.speed_mps, *_NODE_ARRAYS["speed"])
            _dataset(node_group, "buffer", node.buffer_bits, *_NODE_ARRAYS["buffer"])
            _dataset(node_group, "power", node.power_W, "W", "transmit power, summed over outgoing links")
        for link in nominal.links:
            link_group = group.create_group(f"links/{link.name}")
            _dataset(link_group, "power", link.power_W, *_LINK_ARRAYS["power"])
            _dataset(link_group, "rate", link.rate_bps, "bit/s", "planned rate on the link")
        runs = handle.create_group("runs")
        for run in result.runs:
            for policy, flight in run.flights.items():
                flight_group = runs.create_group(f"{run.run:06d}/{policy}")
                _dataset(flight_group, "time", flight.time_s, "s", "step boundaries")
                for node_id in flight.distance_m:
                    node_group = flight_group.create_group(f"nodes/{node_id}")
                    _dataset(node_group, "distance", flight.distance_m[node_id], *_NODE_ARRAYS["distance"])
                    _dataset(node_group, "speed", flight.speed_mps[node_id], *_NODE_ARRAYS["speed"])
                    _dataset(node_group, "buffer", flight.buffer_bits[node_id], *_NODE_ARRAYS["buffer"])
                for name in flight.power_W:
                    link_group = flight_group.create_group(f"links/{name}")
                    _dataset(link_group, "power", flight.power_W[name], *_LINK_ARRAYS["power"])
                    _dataset(link_group, "rate", flight.rate_bps[name], *_LINK_ARRAYS["rate"])
                    if name in flight.measured_offset_dB:
                        _dataset(link_group, "measured_offset", flight.measured_offset_dB[name], "dB",
                                 "measured minus model gain, with the measurement noise (NaN: the link sent "
                                 "nothing, not measured)")
                if policy == "closed-loop":
                    _dataset(flight_group, "replan_latency", np.asarray(flight.replan_latency_s, dtype=float), "s",
                             "wall time of each replan")
                flight_group.attrs.update({
                    "data_bits": flight.data_bits, "delivered_bits": flight.delivered_bits,
                    "transmit_J": flight.transmit_J, "propulsion_J": flight.propulsion_J, "total_J": flight.total_J,
                    "replans": flight.replans, "infeasible_replans": flight.infeasible_replans,
                    "demand_over_capacity": flight.demand_over_capacity,
                })
    return target


def _dataset(group: Any, name: str, values: Any, units: str, long_name: str) -> None:
    dataset = group.create_dataset(name, data=np.asarray(values, dtype=float))
    dataset.attrs["units"] = units
    dataset.attrs["long_name"] = long_name


def read_summary(path: str | Path) -> dict[str, Any]:
    """The aggregates stored in a ``simulation.h5`` (as ``simulation.json`` has them).

    Raises
    ------
    ScenarioError
        If the file is not a simulation aerocomm wrote.
    """
    import h5py

    with _reading(path), h5py.File(path, "r") as handle:
        summary = json.loads(handle.attrs["summary"])
        if not isinstance(summary, dict):
            raise TypeError("the summary attribute is not a JSON mapping")
        return summary


def read_result(path: str | Path) -> SimulationResult:
    """The :class:`~aerocomm_cli.analysis.simulation.SimulationResult` stored in a ``simulation.h5``: every run's
    flights, and the nominal plan rebuilt from its stored speeds, powers and rates on the problem of the
    stored scenario (its solver statistics are not stored: ``stats.solver`` is ``stored``).

    Raises
    ------
    ScenarioError
        If the file is not a simulation aerocomm wrote.
    """
    import h5py

    from aerocomm_cli.model.problem import build_problem
    from aerocomm_cli.scenario import parse_yaml_mapping, scenario_from_dict
    from aerocomm_cli.analysis.simulation import RunResult, SimulationResult
    from aerocomm_cli.analysis.simulation.world import Flight
    from aerocomm_cli.model.solution import SolverStats, build_solution

    with _reading(path), h5py.File(path, "r") as handle:
        attrs = handle.attrs
        if _text(attrs.get("format")) != FORMAT:
            raise ValueError(f"the root attribute format is not {FORMAT!r}")
        scenario_text = _text(handle["scenario_yaml"][()])
        where = f"{path} (stored scenario)"
        scenario = scenario_from_dict(parse_yaml_mapping(scenario_text, where), source=where)
        problem = build_problem(scenario)
        summary = json.loads(attrs["summary"])
        settings = scenario.simulation.model_copy(update={"runs": int(attrs["runs"]), "seed": int(attrs["seed"])})
        group = handle["nominal"]
        time_s = group["time"][()]
        nominal = build_solution(
            problem, method=summary["nominal"]["method"], certified_global=True, time_s=time_s,
            speeds_mps={node.id: group[f"nodes/{node.id}/speed"][()] for node in problem.nodes},
            link_power_W={link: group[f"links/{link[0]}->{link[1]}/power"][()] for link in problem.links},
            link_rate_bps={link: group[f"links/{link[0]}->{link[1]}/rate"][()] for link in problem.links},
            stats=SolverStats("stored", "rebuilt from simulation.h5", 0, 0.0, 0.0, len(time_s) - 1))
        runs = []
        for run_name in sorted(handle["runs"]):
            flights = {}
            for policy in POLICIES:
                flight = handle["runs"][run_name][policy]
                flights[policy] = Flight(
                    policy=policy, time_s=flight["time"][()],
                    distance_m={node_id: flight[f"nodes/{node_id}/distance"][()] for node_id in flight["nodes"]},
                    speed_mps={node_id: flight[f"nodes/{node_id}/speed"][()] for node_id in flight["nodes"]},
                    buffer_bits={node_id: flight[f"nodes/{node_id}/buffer"][()] for node_id in flight["nodes"]},
                    power_W={name: flight[f"links/{name}/power"][()] for name in flight.get("links", {})},
                    rate_bps={name: flight[f"links/{name}/rate"][()] for name in flight.get("links", {})},
                    data_bits=float(flight.attrs["data_bits"]), delivered_bits=float(flight.attrs["delivered_bits"]),
                    transmit_J=float(flight.attrs["transmit_J"]), propulsion_J=float(flight.attrs["propulsion_J"]),
                    replan_latency_s=[float(value) for value in flight["replan_latency"][()]]
                    if "replan_latency" in flight else [],
                    infeasible_replans=int(flight.attrs["infeasible_replans"]),
                    demand_over_capacity=float(flight.attrs["demand_over_capacity"]))
            runs.append(RunResult(int(run_name), flights))
        if not runs:
            raise ValueError("it holds no runs")
    return SimulationResult(problem.name, settings, nominal, runs, scenario_text, problem)


@contextmanager
def _reading(path: str | Path) -> Iterator[None]:
    """Turn what a file that is not a simulation makes h5py, json or numpy raise into one line."""
    try:
        yield
    except ScenarioError:
        raise
    except (OSError, KeyError, ValueError, TypeError, AttributeError, IndexError, RuntimeError) as error:
        detail = " ".join(f"{type(error).__name__}: {error}".split())[:200]
        raise ScenarioError("", f"expected a simulation.h5 written by aerocomm simulate ({detail})",
                            str(path)) from None


def _text(value: Any) -> str:
    return value.decode("utf-8") if isinstance(value, bytes) else str(value)
