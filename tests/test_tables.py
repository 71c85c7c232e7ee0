"""Energies in the unit each column's values read in, never a nonzero value printed as 0."""

from __future__ import annotations

import pytest

from aerocomm_cli.units import energy_column, energy_unit, format_energy, readable


# --------------------------------------------------------------------------- the units of a column


@pytest.mark.parametrize(("values_J", "unit"), [
    ([0.36], "J"), ([0.36, 999.0], "J"), ([0.36, 1668.0, 211421.0], "kJ"), ([309572.16], "kJ"),
    ([3.2e6, 1.0], "MJ"), ([-48.7, 0.0], "J"), ([0.0, None], "kJ"),
])
def test_a_column_of_energies_reads_in_the_unit_of_its_largest_value(values_J, unit):
    assert energy_unit(values_J)[0] == unit


@pytest.mark.parametrize("value", [0.36e-3, 7.2e-5, 1e-6, 0.049, 0.5, 3.0, 123.456])
def test_a_small_nonzero_value_keeps_significant_digits(value):
    text = readable(value, 3)
    assert float(text) != 0 and float(text) == pytest.approx(value, rel=0.05), text


def test_round_off_of_zero_prints_as_zero_and_gaps_stay_empty():
    unit, cells = energy_column([1e-9, None, 2500.0], missing="-")
    assert (unit, cells) == ("kJ", ["0.000", "-", "2.500"])


def test_one_energy_is_written_in_the_unit_it_reads_in():
    assert (format_energy(309572.16), format_energy(0.36), format_energy(2.5e6)) == ("309.57 kJ", "0.36 J", "2.5 MJ")
