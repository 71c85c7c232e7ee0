"""The ``measured-gain`` estimator: each link's model corrected by the gain offsets measured on it.

After a step on which a link sent, the controller measures that link's gain over the step: the
true gain over the model's, in dB, plus the measurement's own noise (``measurement_noise``, drawn
with the run's world). A link that sent nothing in a step is not measured in it. The correction of
a link is the mean of its measurements less ``margin`` times their standard deviation; a link
never measured keeps the model (correction 0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field


def corrected_offset_dB(count: int, total_dB: float, squares_dB2: float, margin_std: float) -> float:
    """The correction of a link [dB]: the mean of its ``count`` measurements (sum ``total_dB``, sum of
    squares ``squares_dB2``) less ``margin_std`` times their (population) standard deviation; 0 when
    ``count`` is 0."""
    if count <= 0:
        return 0.0
    mean = total_dB / count
    return mean - margin_std * spread_dB(count, total_dB, squares_dB2)


def spread_dB(count: int, total_dB: float, squares_dB2: float) -> float:
    """The (population) standard deviation of ``count`` measurements [dB] (0 for fewer than two)."""
    if count <= 1:
        return 0.0
    mean = total_dB / count
    return math.sqrt(max(squares_dB2 / count - mean**2, 0.0))


@dataclass
class GainEstimator:
    """The running sums of each link's measured offsets [dB].

    Attributes
    ----------
    margin_std : float
        Standard deviations of the measurements the correction stays below their mean [-].
    counts, totals_dB, squares_dB2 : dict[tuple[str, str], ...]
        Per link measured so far: the number of measurements, their sum [dB] and their sum of squares [dB^2].
    errors_seen : bool
        True once some link's measurements differ (the model, or the measurement, errs).
    """

    margin_std: float
    counts: dict[tuple[str, str], int] = field(default_factory=dict)
    totals_dB: dict[tuple[str, str], float] = field(default_factory=dict)
    squares_dB2: dict[tuple[str, str], float] = field(default_factory=dict)
    errors_seen: bool = False

    def measure(self, link: tuple[str, str], offset_dB: float) -> None:
        """Add one measurement of ``link``: its measured gain over the model's [dB]."""
        self.counts[link] = self.counts.get(link, 0) + 1
        self.totals_dB[link] = self.totals_dB.get(link, 0.0) + offset_dB
        self.squares_dB2[link] = self.squares_dB2.get(link, 0.0) + offset_dB**2
        self.errors_seen = self.errors_seen or spread_dB(self.counts[link], self.totals_dB[link],
                                                         self.squares_dB2[link]) > 0

    def correction_dB(self, link: tuple[str, str]) -> float:
        """The correction of ``link``'s model gain [dB] (:func:`corrected_offset_dB`)."""
        return corrected_offset_dB(self.counts.get(link, 0), self.totals_dB.get(link, 0.0),
                                   self.squares_dB2.get(link, 0.0), self.margin_std)
