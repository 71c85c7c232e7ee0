"""What each figure of a solution shows, read from its matplotlib objects: no figure or panel
without data, axes that follow the data, legends that name only what is drawn."""

from __future__ import annotations

import numpy as np
import pytest

from aerocomm_cli import api, plots
from aerocomm_cli.mac_figures import several_senders
from conftest import SCENARIOS

APART = """\
name: apart
description: Two UAVs pass the access point at different times and never send at once
horizon: 20 min
radio: {noise_power: 1e-10 W, bandwidth: 100 kHz, antenna_gain: 1, path_loss_exponent: 1.5}
access_point: {position: [0 m, 0 m, 0 m]}
node_defaults: {mass: 3 kg, max_power: 100 W, buffer: 1 GB, drag: {parasitic: 9.26e-4, induced: 2250},
                altitude: 1000 m, speed: 65 km/h, data: 2 MB}
nodes:
  - {id: U1, path: {start: 0 km, end: 21666.666666666668 m}}
  - {id: U2, path: {start: -21666.666666666668 m, end: 0 km}, lateral: 300 m}
solver: {intervals: 200}
"""
"""U1 starts over the access point and flies away, U2 flies towards it: each sends alone."""


@pytest.fixture(scope="module")
def solved():
    """Each case solved once: name -> solution (which carries its problem)."""
    sources = {"apart": APART, "mac": SCENARIOS / "paper_two_node_mac.yaml",
               "ferry": SCENARIOS / "ground_sensors_ferry.yaml", "split": SCENARIOS / "split_over_two_relays.yaml"}
    return {name: api.solve(api.load(source, ["solver.intervals=200"])) for name, source in sources.items()}


def test_two_transmitters_that_never_send_at_once_have_no_capacity_region_figure(solved, tmp_path):
    solution = solved["apart"]
    (order,) = solution.decoding
    assert not several_senders(order).any()  # the case: each sends alone
    written = {path.stem for path in plots.write_figures(solution, solution.problem, tmp_path)}
    assert "mac_AP" in written and "capacity_region_AP" not in written
    assert not list(tmp_path.glob("capacity_region_*"))
    assert plots.capacity_region_receivers(solution) == []


def test_the_mac_figure_of_transmitters_that_never_send_at_once_has_no_empty_priority_panel(solved):
    figure = solved["apart"].plot("mac_AP")
    titles = [axis.get_title() for axis in figure.axes]
    assert len(figure.axes) == 2, titles
    assert titles[1].endswith("never two at once, so no decoding order")
    assert figure.axes[1].get_xlabel() == "time [min]"


@pytest.mark.parametrize("case", ["mac", "ferry", "split"])
def test_a_priority_panel_is_drawn_where_two_send_at_once_and_holds_a_point_at_each_such_instant(solved, case):
    solution = solved[case]
    for order in solution.decoding:
        if not several_senders(order).any():
            continue
        figure = solution.plot(f"mac_{order.receiver}")
        assert len(figure.axes) == 3
        points = np.concatenate([line.get_ydata() for line in figure.axes[2].get_lines()])
        assert np.isfinite(points).sum() >= several_senders(order).sum()


def test_every_capacity_region_figure_written_holds_a_region_of_both_transmitters(solved):
    for case in ("mac", "ferry", "split"):
        solution = solved[case]
        for receiver in plots.capacity_region_receivers(solution):
            (axis,) = solution.plot(f"capacity_region_{receiver}").axes
            pentagons = [line.get_xydata() for line in axis.get_lines() if len(line.get_xdata()) == 6]
            assert pentagons, (case, receiver)
            assert all(np.ptp(shape[:, 0]) > 0 and np.ptp(shape[:, 1]) > 0 for shape in pentagons), (case, receiver)
