"""The channel figure: every link's gain along the flight, as the plan used it, labelled with the model.

A solution's figures include it where its scenario sets ``radio.channel`` to a model other than free
space or sets ``radio.fading`` (:func:`aerocomm_cli.figures.names.default_families`); ``--figures
channel`` draws it for any solution. The gains are :meth:`Problem.link_gain
<aerocomm_cli.model.problem.Problem.link_gain>` at the middle of each interval, where the methods
evaluate them, so the figure shows the channel the plan was made on (a gain map on top included).
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from aerocomm_cli.core import channel as formulas
from aerocomm_cli.core.gain_map import ratio_to_db
from aerocomm_cli.figures.base import BOUND, COLORS, legend_outside, minutes_of, new_figure
from aerocomm_cli.figures.layout import fit_column
from aerocomm_cli.model.channel import PROBABILISTIC_LOS
from aerocomm_cli.model.problem import Problem
from aerocomm_cli.model.solution import Solution, midpoints_m

LINKS_NAMED_MOST = 8
"""The figure draws at most this many links (the first, in link order) and says how many there are."""
BOUNDS_STYLE = {**BOUND, "linewidth": 0.8}
"""The gains with and without a line of sight (probabilistic LoS)."""
MEAN_STYLE = {**BOUNDS_STYLE, "linestyle": ":"}
"""The mean gain before the outage factor (fading)."""


def channel_figure(solution: Solution, problem: Problem) -> Figure:
    """(a) Each link's planned gain [dB] against time; for the probabilistic LoS model also the gains with
    and without a line of sight (dashed, the mean between them), for fading the mean gain before the outage
    factor. (b) With the probabilistic LoS model, each link's elevation angle and its probability of a line
    of sight."""
    channel = problem.channel
    los = channel.model == PROBABILISTIC_LOS
    figure = new_figure("channel", layout=None)
    if not los:
        figure.set_size_inches(figure.get_size_inches()[0], 3.8)
    rows = figure.subplots(2 if los else 1, 1, sharex=True, squeeze=False)[:, 0]
    along = midpoints_m(solution)
    middle_min = 0.5 * (minutes_of(solution)[1:] + minutes_of(solution)[:-1])
    links = solution.links[:LINKS_NAMED_MOST]
    twin = rows[1].twinx() if los else None
    for index, link in enumerate(links):
        color = COLORS[index % len(COLORS)]
        source_m, receiver_m = along[link.source], along.get(link.receiver, 0.0)
        gain_dB = ratio_to_db(np.broadcast_to(problem.link_gain(link.source, link.receiver, source_m, receiver_m),
                                              middle_min.shape))
        rows[0].plot(middle_min, gain_dB, color=color, label=f"{link.source}->{link.receiver}")
        if channel.faded:
            rows[0].plot(middle_min, gain_dB - ratio_to_db(channel.outage_factor), color=color, **MEAN_STYLE)
        if not los:
            continue
        source_xyz = problem.node(link.source).coordinates(source_m)
        receiver_xyz = problem.receiver_coordinates(link.receiver, receiver_m)
        elevation_deg = np.broadcast_to(formulas.elevation_angle_deg(source_xyz, receiver_xyz), middle_min.shape)
        mean_dB = channel.mean_excess_loss_dB(elevation_deg)
        for state_dB in (channel.los_loss_dB, channel.nlos_loss_dB):
            rows[0].plot(middle_min, gain_dB + mean_dB - state_dB, color=color, **BOUNDS_STYLE)
        rows[1].plot(middle_min, elevation_deg, color=color)
        twin.plot(middle_min, channel.los_probability(elevation_deg), color=color, linestyle=":")
    if los:
        rows[0].plot([], [], color="gray", **BOUNDS_STYLE, label="with, without a line of sight")
    if channel.faded:
        rows[0].plot([], [], color="gray", **MEAN_STYLE, label="mean, before the outage factor")
    rows[0].set_ylabel("planned gain [dB]")
    crowd = f" (the first {len(links)} of {len(solution.links)} links)" if len(solution.links) > len(links) else ""
    rows[0].set_title(f"(a) link gains along the flight{crowd}")
    legend_outside(rows[0], fontsize=7.5)
    if los:
        rows[1].set_ylabel("elevation angle [deg]")
        rows[1].set_ylim(0, 90)
        twin.set_ylabel("P_LoS [-]")
        twin.set_ylim(0, 1.02)
        twin.grid(False)
        rows[1].set_title("(b) elevation angle (solid) and P_LoS (dotted)")
    rows[-1].set_xlabel("time [min]")
    heading = figure.suptitle(f"{solution.scenario}: channel ({channel.label()})")
    fit_column(figure, list(rows), twins=[None, twin] if los else None, heading=heading, legend_outside=True)
    return figure
