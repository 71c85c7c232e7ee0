"""The comparison's records: one policy's outcome (:class:`PolicyResult`) and the optimum against
every baseline (:class:`Comparison`, whose ``summary()`` is ``comparison.json``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from aerocomm_cli.model.solution import Solution

POLICIES = ("optimal", "cruise-waterfill", "cruise-constant-power", "cruise-full-power", "fly-hover-communicate",
            "orthogonal", "no-relaying")
"""Every policy, in the order of the table (those that do not apply are left out)."""


@dataclass(frozen=True)
class PolicyResult:
    """One policy's outcome on the scenario.

    Attributes
    ----------
    name : str
    feasible : bool or None
        Whether it delivers every node's data to the access points (None: it could not be
        evaluated, ``note`` says why).
    data_bits, delivered_bits : float
        What is to be delivered and what the policy delivers to access points, in all [bit].
    transmit_J, propulsion_J : dict
        Per node id [J]; None where the policy does not define it (a network at its limit).
    note : str
    solution : Solution or None
        For the policies that are solved (optimal, cruise-waterfill, orthogonal per node, no-relaying).
    """

    name: str
    feasible: bool | None
    data_bits: float
    delivered_bits: float | None
    transmit_J: dict[str, float | None]
    propulsion_J: dict[str, float | None]
    note: str = ""
    solution: Solution | None = field(default=None, repr=False, compare=False)

    @property
    def transmit_total_J(self) -> float | None:
        return _sum_or_none(self.transmit_J.values())

    @property
    def propulsion_total_J(self) -> float | None:
        return _sum_or_none(self.propulsion_J.values())

    @property
    def total_J(self) -> float | None:
        return _sum_or_none((self.transmit_total_J, self.propulsion_total_J))

    def node_total_J(self, node_id: str) -> float | None:
        return _sum_or_none((self.transmit_J[node_id], self.propulsion_J[node_id]))


@dataclass(frozen=True)
class Comparison:
    """The optimum and every baseline that applies (:data:`POLICIES` order)."""

    scenario: str
    optimum: Solution
    policies: tuple[PolicyResult, ...]
    elapsed_s: float = 0.0

    def policy(self, name: str) -> PolicyResult:
        return next(policy for policy in self.policies if policy.name == name)

    def __repr__(self) -> str:
        from aerocomm_cli.core.notebook import comparison_text

        return comparison_text(self)

    def _repr_html_(self) -> str:
        from aerocomm_cli.core.notebook import comparison_html

        return comparison_html(self)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(policy.name for policy in self.policies)

    def savings(self, policy: PolicyResult) -> dict[str, float | None]:
        """What the optimum saves against ``policy``, as fractions of the policy's energy (None unless it
        is feasible)."""
        best = self.policy("optimal")
        if not policy.feasible:
            return {"transmit": None, "total": None}
        return {"transmit": _saving(best.transmit_total_J, policy.transmit_total_J),
                "total": _saving(best.total_J, policy.total_J)}

    @property
    def optimum_above(self) -> tuple[str, ...]:
        """Feasible baselines the optimum spends more than (a local optimum; empty for a global one)."""
        best = self.policy("optimal").total_J
        return tuple(policy.name for policy in self.policies if policy.name != "optimal" and policy.feasible
                     and policy.total_J is not None and best > policy.total_J * (1 + 1e-9))

    def summary(self) -> dict[str, Any]:
        """The ``comparison.json`` mapping."""
        return {
            "scenario": self.scenario,
            "data_bits": self.policy("optimal").data_bits,
            "policies": {
                policy.name: {
                    "feasible": policy.feasible,
                    "delivered_bits": policy.delivered_bits,
                    "energy_J": {"total": policy.total_J, "transmit": policy.transmit_total_J,
                                 "propulsion": policy.propulsion_total_J},
                    "nodes": {node_id: {"transmit_J": policy.transmit_J[node_id],
                                        "propulsion_J": policy.propulsion_J[node_id]}
                              for node_id in policy.transmit_J},
                    "savings": self.savings(policy),
                }
                for policy in self.policies
            },
            "notes": {policy.name: policy.note for policy in self.policies if policy.note},
            "prices": self.optimum.summary()["prices"],
            "optimum": {"method": self.optimum.method, "certified_global": self.optimum.certified_global,
                        "duality_gap_J": self.optimum.stats.duality_gap_J, "intervals": len(self.optimum.time_s) - 1,
                        "above_baselines": list(self.optimum_above)},
        }


def _sum_or_none(values) -> float | None:
    values = list(values)
    return None if any(value is None for value in values) else float(sum(values))


def _saving(optimal_J: float | None, baseline_J: float | None) -> float | None:
    if optimal_J is None or baseline_J is None or baseline_J <= 0:
        return None
    return (baseline_J - optimal_J) / baseline_J
