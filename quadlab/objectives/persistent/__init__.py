"""Solvers for persistent missions (runs that never end) on the product ``T x B``.

=====================  =======================================================
``gap``                  worst-case: the least worst-case gap between pi-visits
``probability``          max-probability: almost-sure generalised-Büchi region, then reachability
``persistent_synthesis`` the persistent pipeline: E -> T -> B -> P -> solver -> C
=====================  =======================================================
"""

from quadlab.objectives.persistent.gap import GapSolution, GapStrategy, solve_gap
from quadlab.objectives.persistent.probability import ProbabilityStrategy, almost_sure_region, persistent_max_probability

__all__ = [
    "GapSolution",
    "GapStrategy",
    "ProbabilityStrategy",
    "almost_sure_region",
    "persistent_max_probability",
    "solve_gap",
]
