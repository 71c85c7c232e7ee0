"""Solutions as xarray Datasets and pandas DataFrames; solution.h5 as a netCDF-4 file (xarray.open_datatree)."""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from aerocomm_cli.io import frames, hdf5
from aerocomm_cli import pipeline
from aerocomm_cli.cli import app
from aerocomm_cli.errors import ScenarioError
from aerocomm_cli.model.problem import build_problem
from aerocomm_cli.runs.solution import Solution
from aerocomm_cli.scenario import load_scenario

from conftest import MAC, SCENARIOS

xr = pytest.importorskip("xarray")
pd = pytest.importorskip("pandas")
pytest.importorskip("h5netcdf")

FERRY = SCENARIOS / "ground_sensors_ferry.yaml"
K = 60

UNITS = {
    "distance": "m", "position": "m", "speed": "m/s", "buffer": "bit", "power": "W", "rate": "bit/s", "thrust": "N",
    "link_power": "W", "link_rate": "bit/s", "data": "bit", "delivered": "bit", "relayed": "bit",
    "transmit_energy": "J", "propulsion_energy": "J", "extra_propulsion_energy": "J", "decoding_rank": "1",
    "time": "s", "interval": "s", "duration": "s", "sic_priority": "1",
}
NODE_ARRAYS = {"distance": "distance_m", "position": "position_m", "speed": "speed_mps", "buffer": "buffer_bits",
               "power": "power_W", "rate": "rate_bps", "thrust": "thrust_N"}
NODE_SCALARS = {"data": "data_bits", "delivered": "delivered_bits", "relayed": "relayed_bits",
                "transmit_energy": "transmit_J", "propulsion_energy": "propulsion_J",
                "extra_propulsion_energy": "extra_propulsion_J"}


def _solve(path):
    scenario, text = load_scenario(path, [f"solver.intervals={K}"])
    return Solution.of(pipeline.solve(build_problem(scenario))), text


@pytest.fixture(scope="module")
def mac():
    return _solve(MAC)


@pytest.fixture(scope="module")
def ferry():
    return _solve(FERRY)


@pytest.fixture(scope="module", params=["mac", "ferry"])
def solved(request):
    return request.getfixturevalue(request.param)


@pytest.fixture(scope="module")
def written(solved, tmp_path_factory):
    solution, text = solved
    path = tmp_path_factory.mktemp("h5") / "solution.h5"
    hdf5.write_solution(path, solution, text)
    return path


# --------------------------------------------------------------------------- to_xarray


def test_to_xarray_of_the_two_node_mac_has_the_right_shapes_coordinates_and_units(mac):
    solution, _ = mac
    ds = frames.to_xarray(solution)
    assert dict(ds.sizes) == {"node": 2, "time": K + 1, "interval": K, "link": 2, "xyz": 3}
    assert list(ds.node.values) == ["U1", "U2"]
    assert list(ds.link.values) == ["U1->AP", "U2->AP"]
    assert list(ds.source.values) == ["U1", "U2"] and list(ds.receiver.values) == ["AP", "AP"]
    assert ds.source.dims == ds.receiver.dims == ("link",)
    assert list(ds.xyz.values) == ["x", "y", "z"]
    np.testing.assert_array_equal(ds.time.values, solution.time_s)
    np.testing.assert_allclose(ds.interval.values, (np.arange(K) + 0.5) * 1200.0 / K)  # 20 min, uniform
    np.testing.assert_allclose(ds.duration.values, 1200.0 / K)
    assert ds.position.dims == ("node", "time", "xyz")
    assert ds.speed.dims == ("node", "time") and ds.power.dims == ("node", "interval")
    assert ds.link_rate.dims == ("link", "interval") and ds.transmit_energy.dims == ("node",)
    for name, units in UNITS.items():
        assert ds[name].attrs["units"] == units, name
    for name in [*ds.data_vars, *ds.coords]:
        assert ds[name].attrs["long_name"], name
        assert ("units" in ds[name].attrs) is (ds[name].dtype.kind not in "OSU"), name  # text has no units
    assert ds.attrs["scenario"] == "paper-two-node-mac" and ds.attrs["method"] == solution.method
    assert ds.attrs["status"] == solution.status and ds.attrs["certified_global"] == 1
    assert ds.attrs["total_J"] == pytest.approx(solution.total_J)
    assert ds.attrs["transmit_J"] == pytest.approx(solution.transmit_J)
    assert ds.attrs["propulsion_J"] == pytest.approx(solution.propulsion_J)
    # U2 flies 1000 m to the side of U1, both at 1000 m altitude and the fixed 65 km/h
    np.testing.assert_allclose(ds.position.sel(xyz="z"), 1000.0)
    np.testing.assert_allclose(ds.position.sel(node="U2", xyz="y") - ds.position.sel(node="U1", xyz="y"), 1000.0)
    np.testing.assert_allclose(ds.speed, 65 / 3.6)


def test_to_xarray_holds_the_solutions_values(solved):
    solution, _ = solved
    ds = frames.to_xarray(solution)
    for node in solution.nodes:
        for name, attribute in NODE_ARRAYS.items():
            np.testing.assert_array_equal(ds[name].sel(node=node.id).values, getattr(node, attribute))
        for name, attribute in NODE_SCALARS.items():
            assert float(ds[name].sel(node=node.id)) == getattr(node, attribute)
    for link in solution.links:
        np.testing.assert_array_equal(ds.link_power.sel(link=link.name).values, link.power_W)
        np.testing.assert_array_equal(ds.link_rate.sel(link=link.name).values, link.rate_bps)
        assert ds.source.sel(link=link.name) == link.source and ds.receiver.sel(link=link.name) == link.receiver
    # energies from the arrays, on the (possibly non-uniform) grid
    np.testing.assert_allclose((ds.power * ds.duration).sum("interval"), ds.transmit_energy, rtol=1e-12)
    np.testing.assert_allclose(float(ds.transmit_energy.sum() + ds.propulsion_energy.sum()), solution.total_J)
    for order in solution.decoding:
        for column, transmitter in enumerate(order.transmitters):
            np.testing.assert_array_equal(
                ds.decoding_rank.sel(link=f"{transmitter}->{order.receiver}").values, order.rank[:, column]
            )


def test_to_xarray_of_the_ferry_has_static_sensors_a_relay_and_a_non_uniform_grid(ferry):
    solution, _ = ferry
    ds = frames.to_xarray(solution)
    assert list(ds.node.values) == ["S1", "S2", "R"]
    assert list(ds.link.values) == ["S1->R", "S2->R", "R->AP"]
    durations = np.diff(solution.time_s)
    assert np.ptp(durations) > 1.0  # non-uniform
    np.testing.assert_allclose(ds.interval.values, solution.time_s[:-1] + durations / 2)
    np.testing.assert_allclose(ds.duration.values, durations)
    for sensor, x in (("S1", -19200.0), ("S2", -18200.0)):
        np.testing.assert_array_equal(ds.distance.sel(node=sensor), 0.0)
        np.testing.assert_allclose(ds.position.sel(node=sensor), np.tile([x, 0.0, 0.0], (K + 1, 1)))
        assert float(ds.propulsion_energy.sel(node=sensor)) == 0.0
    relay = ds.sel(node="R")
    np.testing.assert_allclose(relay.position.isel(time=0), [-19200.0, 0.0, 1000.0])
    np.testing.assert_allclose(relay.position.isel(time=-1), [0.0, 0.0, 1000.0], atol=1e-6)
    assert float(relay.relayed) == pytest.approx(2 * 10 * 8e6, rel=1e-6)
    assert float(relay.delivered) == pytest.approx(float(relay.relayed), rel=1e-6)
    assert np.isnan(ds.decoding_rank.sel(link="R->AP")).all()  # a single transmitter: no SIC order
    assert np.isfinite(ds.decoding_rank.sel(link="S1->R")).any()


def test_to_xarray_writes_to_netcdf_and_reads_back_identical(mac, tmp_path):
    ds = frames.to_xarray(mac[0])
    ds.to_netcdf(tmp_path / "ds.nc", engine="h5netcdf")
    with xr.open_dataset(tmp_path / "ds.nc", engine="h5netcdf") as back:
        xr.testing.assert_identical(back.load(), ds)


# --------------------------------------------------------------------------- to_dataframes, to_dataframe


def test_to_dataframes_gives_one_tidy_table_per_grid(solved):
    solution, _ = solved
    tables = frames.to_dataframes(solution)
    assert list(tables) == ["samples", "intervals", "links", "nodes"]
    for name, table in tables.items():
        assert list(table.columns) == list(frames.TABLES[name]), name
    nodes, links = len(solution.nodes), len(solution.links)
    assert len(tables["samples"]) == nodes * (K + 1)
    assert len(tables["intervals"]) == nodes * K
    assert len(tables["links"]) == links * K
    assert len(tables["nodes"]) == nodes
    # no column holds grid points and intervals at once, and none says which grid a row is on
    assert not {"kind", "grid", "id"} & {column for table in tables.values() for column in table.columns}
    assert "time_s" not in tables["intervals"] and "time_s" not in tables["links"]


def test_the_samples_table_has_a_row_per_node_and_grid_point(solved):
    solution, _ = solved
    samples = frames.to_dataframe(solution, "samples")
    for node in solution.nodes:
        rows = samples[samples.node == node.id]
        np.testing.assert_array_equal(rows["sample"], np.arange(K + 1))
        np.testing.assert_array_equal(rows.time_s, solution.time_s)
        np.testing.assert_array_equal(rows.distance_m, node.distance_m)
        np.testing.assert_array_equal(rows[["x_m", "y_m", "z_m"]].to_numpy(), node.position_m)
        np.testing.assert_array_equal(rows.speed_mps, node.speed_mps)
        np.testing.assert_array_equal(rows.buffer_bits, node.buffer_bits)
    assert not samples.isna().any().any()


def test_the_intervals_table_has_start_end_and_duration_and_sums_to_the_energies(solved):
    solution, _ = solved
    intervals = frames.to_dataframe(solution, "intervals")
    durations = np.diff(solution.time_s)
    for node in solution.nodes:
        rows = intervals[intervals.node == node.id]
        np.testing.assert_array_equal(rows.interval, np.arange(K))
        np.testing.assert_array_equal(rows.start_s, solution.time_s[:-1])
        np.testing.assert_array_equal(rows.end_s, solution.time_s[1:])
        np.testing.assert_array_equal(rows.duration_s, durations)
        np.testing.assert_array_equal(rows.speed_mps, node.speed_mps[1:])  # the speed flown on the interval
        np.testing.assert_array_equal(rows.power_W, node.power_W)
        np.testing.assert_array_equal(rows.rate_bps, node.rate_bps)
        np.testing.assert_array_equal(rows.thrust_N, node.thrust_N)
    energy = (intervals.power_W * intervals.duration_s).groupby(intervals.node).sum()
    for node in solution.nodes:
        assert energy[node.id] == pytest.approx(node.transmit_J, rel=1e-12)
    assert not intervals.isna().any().any()


def test_the_links_table_names_source_and_receiver_in_their_own_columns(solved):
    solution, _ = solved
    links = frames.to_dataframe(solution, "links")
    assert not links.source.str.contains("->").any() and not links.receiver.str.contains("->").any()
    for link in solution.links:
        rows = links[(links.source == link.source) & (links.receiver == link.receiver)]
        assert len(rows) == K
        np.testing.assert_array_equal(rows.interval, np.arange(K))
        np.testing.assert_array_equal(rows.duration_s, np.diff(solution.time_s))
        np.testing.assert_array_equal(rows.power_W, link.power_W)
        np.testing.assert_array_equal(rows.rate_bps, link.rate_bps)
    delivered = links[links.receiver == "AP"]
    assert ((delivered.rate_bps * delivered.duration_s).sum()
            == pytest.approx(sum(node.delivered_bits for node in solution.nodes), rel=1e-9))
    for order in solution.decoding:
        for column, transmitter in enumerate(order.transmitters):
            rows = links[(links.source == transmitter) & (links.receiver == order.receiver)]
            np.testing.assert_array_equal(rows.decoding_rank, order.rank[:, column])


def test_the_nodes_table_has_a_row_per_node(solved):
    solution, _ = solved
    table = frames.to_dataframe(solution, "nodes").set_index("node")
    assert list(table.index) == [node.id for node in solution.nodes]
    for node in solution.nodes:
        for column in table.columns:
            assert table.loc[node.id, column] == getattr(node, column), column


def test_to_dataframe_gives_the_samples_by_default_and_refuses_an_unknown_table(mac):
    solution, _ = mac
    pd.testing.assert_frame_equal(solution.to_dataframe(), frames.to_dataframe(solution, "samples"))
    pd.testing.assert_frame_equal(solution.to_dataframe("links"), solution.to_dataframes()["links"])
    with pytest.raises(ValueError, match="^no table 'interval': expected one of samples, intervals, links, nodes$"):
        solution.to_dataframe("interval")


def test_the_tables_and_the_dataset_agree(mac):
    solution, _ = mac
    ds, tables = frames.to_xarray(solution), frames.to_dataframes(solution)
    speeds = tables["samples"].pivot(index="time_s", columns="node", values="speed_mps")[list(ds.node.values)]
    np.testing.assert_array_equal(speeds.to_numpy(), ds.speed.transpose("time", "node").to_numpy())
    links = tables["links"]
    powers = links.assign(link=links.source + "->" + links.receiver).pivot(
        index="interval", columns="link", values="power_W")[list(ds.link.values)]
    np.testing.assert_array_equal(powers.to_numpy(), ds.link_power.transpose("interval", "link").to_numpy())
    np.testing.assert_array_equal(tables["intervals"].duration_s.to_numpy()[:K], ds.duration.values)


@pytest.mark.parametrize(("function", "module", "message"), [
    (frames.to_xarray, "xarray", "to_xarray needs xarray: pip install 'aerocomm_cli[xarray]'"),
    (frames.to_dataframe, "pandas", "to_dataframe needs pandas: pip install 'aerocomm_cli[xarray]'"),
    (frames.to_dataframes, "pandas", "to_dataframe needs pandas: pip install 'aerocomm_cli[xarray]'"),
])
def test_without_the_optional_packages_the_frames_say_what_to_install(mac, monkeypatch, function, module, message):
    monkeypatch.setitem(sys.modules, module, None)  # import raises ImportError
    with pytest.raises(ImportError) as raised:
        function(mac[0])
    assert str(raised.value) == message


# --------------------------------------------------------------------------- solution.h5


def test_a_written_solution_round_trips_to_the_same_dataset(solved, written):
    solution, text = solved
    read, scenario_yaml = hdf5.read_solution(written)
    assert scenario_yaml == text
    assert read.certified_global is solution.certified_global and read.failures == solution.failures
    xr.testing.assert_identical(frames.to_xarray(read), frames.to_xarray(solution))
    for table, frame in frames.to_dataframes(solution).items():
        pd.testing.assert_frame_equal(frames.to_dataframe(read, table), frame)


def test_xarray_open_dataset_of_solution_h5_gives_the_solutions_dataset_at_the_root(solved, written):
    solution, text = solved
    ds = frames.to_xarray(solution)
    with xr.open_dataset(written, engine="h5netcdf") as opened:
        assert not any(dim.startswith("phony_dim") for dim in opened.dims), opened.dims
        assert opened.attrs["Conventions"] == "CF-1.10"
        assert opened.attrs["format_version"] == hdf5.FORMAT_VERSION
        assert set(opened.coords) == set(ds.coords)
        assert set(opened.data_vars) == set(ds.data_vars) | {"scenario_yaml"}
        root = opened[list(ds.data_vars)].load()
        xr.testing.assert_identical(root.drop_attrs(deep=False).assign_attrs(ds.attrs), ds)
        for key, value in ds.attrs.items():
            if key != "failures":  # a list of lines in the file
                assert opened.attrs[key] == value, key
        assert opened.scenario_yaml.item() == text


def test_solution_h5_has_no_attribute_that_grows_with_the_grid_or_the_network(solved, written):
    solution, _ = solved
    sizes = {}
    with h5py.File(written, "r") as file:
        file.visititems(lambda name, item: sizes.update(
            {f"{name}@{key}": np.asarray(value).size for key, value in item.attrs.items()
             if key not in {"DIMENSION_LIST", "REFERENCE_LIST"}}))
        sizes.update({f"/@{key}": np.asarray(value).size for key, value in file.attrs.items()})
    assert max(sizes.values()) <= max(len(solution.decoding), len(solution.failures), 1), sizes


def test_text_coordinates_have_no_units_and_every_number_has_units(solved, written):
    with xr.open_dataset(written, engine="h5netcdf") as opened:
        for name, variable in {**opened.coords, **opened.data_vars}.items():
            assert variable.attrs["long_name"], name
            if variable.dtype.kind in "OSU" or name == "scenario_yaml":
                assert "units" not in variable.attrs, name
            else:
                assert variable.attrs["units"] == UNITS[name], name


def test_solution_h5_also_opens_as_a_datatree_with_the_solver_and_the_checks(written):
    with xr.open_datatree(written, engine="h5netcdf") as tree:
        every_dim = {dim for node in tree.subtree for dim in node.dataset.dims}
        assert not any(dim.startswith("phony_dim") for dim in every_dim), every_dim
        assert set(tree.children) == {"solver", "check"}
        assert tree["solver"].attrs["intervals"] == K
        assert "data_error_rel" in tree["check"].attrs


def test_a_result_of_more_than_8180_intervals_is_written_and_opens(tmp_path):
    """A K-element attribute would pass HDF5's 64 KiB object header limit near 8180 intervals."""
    scenario, text = load_scenario(SCENARIOS / "paper_single_node.yaml", ["solver.intervals=9000"])
    solution = pipeline.solve(build_problem(scenario))
    hdf5.write_solution(tmp_path / "solution.h5", solution, text)
    read, _ = hdf5.read_solution(tmp_path / "solution.h5")
    np.testing.assert_array_equal(read.node("U1").power_W, solution.node("U1").power_W)
    with xr.open_dataset(tmp_path / "solution.h5", engine="h5netcdf") as opened:
        assert opened.sizes["interval"] == 9000
        np.testing.assert_allclose(float((opened.power * opened.duration).sum()), solution.transmit_J, rtol=1e-12)


def test_solution_h5_reads_with_h5py_with_scales_units_and_versions(solved, written):
    solution, _ = solved
    with h5py.File(written, "r") as file:
        assert int(file.attrs["format_version"]) == 4
        assert bool(file.attrs["certified_global"]) is solution.certified_global
        for key in ("aerocomm_version", "numpy_version", "casadi_version", "ipopt_version", "h5py_version"):
            assert file.attrs[key], key
        assert file.attrs["numpy_version"] == np.__version__ and file.attrs["h5py_version"] == h5py.__version__
        assert file.attrs["ipopt_version"].count(".") == 2  # e.g. 3.14.19, from casadi's libipopt
        np.testing.assert_array_equal(file["time"][()], solution.time_s)
        np.testing.assert_array_equal(file["duration"][()], np.diff(solution.time_s))
        assert list(file["node"].asstr()[()]) == [node.id for node in solution.nodes]
        assert list(file["link"].asstr()[()]) == [link.name for link in solution.links]
        assert list(file["source"].asstr()[()]) == [link.source for link in solution.links]
        datasets = []
        file.visititems(lambda name, item: datasets.append(item) if isinstance(item, h5py.Dataset) else None)
        for dataset in datasets:
            assert dataset.attrs["long_name"], dataset.name
            if dataset.is_scale:
                assert dataset.ndim == 1 and dataset.name[1:] in {"time", "interval", "node", "link", "xyz"}
                continue
            for axis in dataset.dims:
                assert len(axis) == 1, dataset.name  # one scale on every dimension
        for index, node in enumerate(solution.nodes):
            np.testing.assert_array_equal(file["position"][index], node.position_m)
            np.testing.assert_array_equal(file["speed"][index], node.speed_mps)
            assert file["transmit_energy"][index] == node.transmit_J
        assert file["speed"].attrs["units"] == "m/s"
        assert [axis[0] for axis in file["position"].dims] == [file["node"], file["time"], file["xyz"]]
        assert [axis[0] for axis in file["link_rate"].dims] == [file["link"], file["interval"]]
        assert file["link_rate"].attrs["coordinates"] == "duration source receiver"


FORMAT_3 = Path(__file__).parent / "data" / "format3" / "paper-two-node-mac" / "solution.h5"
"""A result written by aerocomm 0.1.0 in format 3 (a group per node, link and receiver), 40 intervals."""


def test_files_of_format_3_are_still_read_and_verify(runner, tmp_path):
    solution, text = hdf5.read_solution(FORMAT_3)
    assert [node.id for node in solution.nodes] == ["U1", "U2"]
    assert [link.name for link in solution.links] == ["U1->AP", "U2->AP"]
    assert solution.decoding[0].transmitters == ("U1", "U2") and solution.decoding[0].rho is not None
    copy = tmp_path / "paper-two-node-mac"
    shutil.copytree(FORMAT_3.parent, copy)
    result = runner.invoke(app, ["verify", str(copy / "solution.h5")])
    assert result.exit_code == 0, result.output
    assert "digest_mismatch" in result.output and "not sealed" not in result.output
    rewritten = tmp_path / "format4.h5"
    hdf5.write_solution(rewritten, solution, text)
    xr.testing.assert_identical(frames.to_xarray(hdf5.read_solution(rewritten)[0]), frames.to_xarray(solution))


def test_files_of_format_2_are_still_read_and_others_refused(tmp_path):
    old = tmp_path / "format2.h5"
    shutil.copy(FORMAT_3, old)
    with h5py.File(old, "r+") as file:
        file.attrs["format_version"] = 2
        file.attrs["certified_global"] = True  # as format 2 stored it
    solution, _ = hdf5.read_solution(old)
    assert solution.certified_global is True
    with h5py.File(old, "r+") as file:
        file.attrs["format_version"] = 99
    with pytest.raises(ScenarioError, match="not an aerocomm result file of format 2, 3 or 4"):
        hdf5.read_solution(old)
