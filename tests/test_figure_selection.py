"""Which figures are written, at what resolution, and what they cost: ``--figures`` and ``--dpi`` on
``solve`` and ``plot``, and a swarm's figures of all nodes and receivers instead of one each."""

from __future__ import annotations

import time

import numpy as np
import pytest
from PIL import Image

from aerocomm_cli import api
from aerocomm_cli.figures import plots
from aerocomm_cli.cli import app
from conftest import MAC, PAPER_SINGLE, SCENARIOS, one_error_line, the_result

FAST = ["--set", "solver.intervals=200"]
FIGURE_FAMILIES = ("node", "nodes", "buffers", "geometry", "energy", "mac", "multiple_access", "capacity_region",
                   "channel")
"""The names of ``--figures``, as docs/outputs.md gives them."""
DEFAULT_DPI = 110
SIZES = {"mac": (7.5, 8.0), "node": (7.5, 7.0)}
"""The sizes of the MAC and node figures [inch]."""


def _stems(folder) -> set[str]:
    return {path.stem for path in folder.glob("*.png")}


@pytest.fixture(scope="module")
def mac_result(tmp_path_factory):
    """The paper's two-node MAC solved once through the CLI, without figures: its solution.h5."""
    from typer.testing import CliRunner

    out = tmp_path_factory.mktemp("mac")
    done = CliRunner().invoke(app, ["solve", str(MAC), *FAST, "-o", str(out), "--no-plots"])
    assert done.exit_code == 0, done.output
    return the_result(out, "paper-two-node-mac") / "solution.h5"


def test_solve_writes_only_the_figures_named(runner, tmp_path):
    done = runner.invoke(app, ["solve", str(MAC), *FAST, "-o", str(tmp_path), "--figures", "geometry,mac"])
    assert done.exit_code == 0, done.output
    assert _stems(the_result(tmp_path, "paper-two-node-mac")) == {"geometry", "mac_AP"}
    assert done.stdout.rstrip().endswith("and 2 figures")


def test_plot_writes_only_the_figures_named_and_takes_the_option_repeated(runner, mac_result, tmp_path):
    done = runner.invoke(app, ["plot", str(mac_result), "-o", str(tmp_path), "--figures", "node",
                               "--figures", "capacity_region"])
    assert done.exit_code == 0, done.output
    assert _stems(tmp_path) == {"node_U1", "node_U2", "capacity_region_AP"}
    assert [line.split("/")[-1] for line in done.stdout.splitlines()] == ["node_U1.png", "node_U2.png",
                                                                         "capacity_region_AP.png"]


@pytest.mark.parametrize("command", ["solve", "plot"])
def test_an_unknown_figure_is_one_line_that_lists_the_figures(runner, mac_result, tmp_path, command):
    target = str(MAC) if command == "solve" else str(mac_result)
    done = runner.invoke(app, [command, target, "-o", str(tmp_path / "out"), "--figures", "geometry,map"])
    assert one_error_line(done) == f"error: --figures: no figure 'map'; the figures are {', '.join(FIGURE_FAMILIES)}"
    assert not (tmp_path / "out").exists()  # solve stops before it solves


@pytest.mark.parametrize(("command", "dpi"), [("solve", 60), ("plot", 200)])
def test_dpi_sets_the_resolution_of_every_figure(runner, mac_result, tmp_path, command, dpi):
    target = str(MAC) if command == "solve" else str(mac_result)
    done = runner.invoke(app, [command, target, *(FAST if command == "solve" else []), "-o", str(tmp_path),
                               "--dpi", str(dpi), "--figures", "node,energy,mac"])
    assert done.exit_code == 0, done.output
    folder = the_result(tmp_path, "paper-two-node-mac") if command == "solve" else tmp_path
    with Image.open(folder / "mac_AP.png") as image:
        assert image.size == tuple(round(inch * dpi) for inch in SIZES["mac"])
        assert round(image.info["dpi"][0]) == dpi
    with Image.open(folder / "node_U1.png") as image:
        assert image.size == tuple(round(inch * dpi) for inch in SIZES["node"])


def test_without_dpi_the_figures_keep_their_resolution(mac_result, tmp_path):
    from aerocomm_cli.io.hdf5 import load_result

    (written,) = plots.write_figures(*load_result(mac_result), tmp_path, families=("mac",))
    with Image.open(written) as image:
        assert image.size == tuple(round(inch * DEFAULT_DPI) for inch in SIZES["mac"])


@pytest.mark.parametrize("command", ["solve", "plot"])
@pytest.mark.parametrize("value", ["0", "-3", "49", "601", "many", "1e3", "72.5", ""])
def test_a_bad_dpi_is_one_line_and_writes_nothing(runner, mac_result, tmp_path, command, value):
    target = str(MAC) if command == "solve" else str(mac_result)
    done = runner.invoke(app, [command, target, "-o", str(tmp_path / "out"), "--dpi", value])
    line = one_error_line(done)
    assert line.startswith("error: --dpi: expected ") and "50 to 600" in line, line
    assert not (tmp_path / "out").exists()


def test_figures_and_no_plots_together_are_refused(runner, tmp_path):
    done = runner.invoke(app, ["solve", str(MAC), "-o", str(tmp_path), "--figures", "geometry", "--no-plots"])
    assert one_error_line(done) == "error: --figures: give at most one of --figures and --no-plots"


def test_instants_for_a_capacity_region_that_is_not_drawn_are_refused(runner, mac_result, tmp_path):
    done = runner.invoke(app, ["plot", str(mac_result), "-o", str(tmp_path), "--at", "8", "--figures", "mac"])
    assert one_error_line(done).startswith("error: --at: the instants are those of the capacity-region figures")


@pytest.fixture(scope="module")
def swarm():
    return api.solve(api.load(SCENARIOS / "swarm_16_relaying.yaml", ["solver.intervals=40", "solver.tolerance=0.05"]))


def test_a_swarm_gets_one_figure_of_all_nodes_and_one_of_all_receivers_instead_of_one_each(swarm, tmp_path):
    written = [path.stem for path in plots.write_figures(swarm, swarm.problem, tmp_path)]
    assert written == ["nodes", "buffers", "geometry", "energy", "multiple_access"]
    nodes = swarm.plot("nodes")
    assert [axis.get_title() for axis in nodes.axes if axis.get_title()] == [
        "(a) transmit power of each node", "(b) data rate of each node", "(c) data held of each node"]
    assert "every node at 65 km/h" in nodes.get_suptitle() and "--figures node" in nodes.get_suptitle()
    power = nodes.axes[0]
    assert [label.get_text() for label in power.get_yticklabels()] == [node.id for node in swarm.nodes]
    receivers = swarm.plot("multiple_access")
    (rate_axis, count_axis, *_) = receivers.axes
    receiving = [order for order in swarm.decoding if np.sum(np.any(np.isfinite(order.rank), axis=0)) >= 2]
    assert len(rate_axis.get_yticks()) == len(receiving) > 8
    assert "--figures mac,capacity_region" in receivers.get_suptitle()


def test_every_figure_of_a_swarm_can_still_be_asked_for(swarm, tmp_path):
    asked = plots.figure_makers(swarm, swarm.problem, families=("node", "mac"))
    assert len([name for name in asked if name.startswith("node_")]) == len(swarm.nodes)
    receiving = [order for order in swarm.decoding if np.sum(np.any(np.isfinite(order.rank), axis=0)) >= 2]
    assert len([name for name in asked if name.startswith("mac_")]) == len(receiving)
    assert swarm.plot("node_U3").axes[0].get_title().startswith("(a) U3")  # by name, whatever the default


def test_a_network_of_few_nodes_keeps_a_figure_for_each(tmp_path):
    solution = api.solve(api.load(SCENARIOS / "relay_chain.yaml", ["solver.intervals=60"]))
    assert list(plots.figure_makers(solution, solution.problem)) == [
        "node_U1", "node_U2", "node_U3", "buffers", "geometry", "energy"]


def test_the_buffers_of_a_crowd_have_a_legend_of_kinds_of_line_not_of_nodes(swarm):
    (axis,) = swarm.plot("buffers").axes
    labels = [text.get_text() for text in axis.get_legend().get_texts()]
    assert labels == ["in buffer", "received from other nodes"]
    assert axis.get_title() == "swarm-16-relaying: buffers of 16 nodes, colours by node"


def test_drawing_a_swarm_costs_less_than_solving_it(tmp_path, swarm_16_solved):
    """A swarm's default figures (a few of all nodes, not 31 of one each) cost less than its solve, in
    processor time (of this process alone: drawn here, one after the other)."""
    solution, solving = swarm_16_solved
    started = time.process_time()
    written = plots.write_figures(solution, solution.problem, tmp_path, workers=1)
    drawing = time.process_time() - started
    assert len(written) == 5
    assert drawing < solving, (drawing, solving)


@pytest.mark.parametrize("value", ["", " , "])
def test_figures_given_without_a_name_is_one_line(runner, tmp_path, value):
    done = runner.invoke(app, ["solve", str(MAC), "-o", str(tmp_path / "out"), "--figures", value])
    assert one_error_line(done) == f"error: --figures: expected names of figures: {', '.join(FIGURE_FAMILIES)}"


def test_plot_asked_for_figures_the_result_does_not_have_says_which_it_has(runner, tmp_path):
    done = runner.invoke(app, ["solve", str(PAPER_SINGLE), "-o", str(tmp_path), "--no-plots"])
    assert done.exit_code == 0, done.output
    asked = runner.invoke(app, ["plot", str(the_result(tmp_path, "paper-single-node") / "solution.h5"), "-o", str(tmp_path / "f"),
                                "--figures", "capacity_region,mac"])
    assert one_error_line(asked) == ("error: --figures: this result has no figure of mac, capacity_region "
                                     "(its figures: node_U1, buffers, geometry, energy)")


def test_plot_at_on_a_result_without_a_capacity_region_is_bad_input_and_writes_nothing(runner, tmp_path,
                                                                                         paper_solved_with_figures):
    _, folder = paper_solved_with_figures
    out = tmp_path / "figures"
    plotted = runner.invoke(app, ["plot", str(folder / "solution.h5"), "-o", str(out), "--at", "5"])
    assert plotted.exit_code == 1 and "no capacity-region figure" in plotted.stderr
    assert not out.exists()
