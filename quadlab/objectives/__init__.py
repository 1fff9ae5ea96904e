"""What a policy optimises, and the solvers behind it (Sec. III-B and beyond).

One class per objective, each in its own module, all built on
:class:`~quadlab.objectives.base.Objective`:

* :class:`WorstCase` (:mod:`.worst_case`): the paper's min-max policy, the default;
* :class:`MaxProbability` (:mod:`.max_probability`): the highest probability of acceptance;
* :class:`ExpectedDistance` (:mod:`.expected_distance`): the least expected distance;
* :class:`Budget` (:mod:`.budget`): the highest probability of acceptance within D metres.

The solvers:

* :mod:`.minmax`: the paper's value iteration and the exact min-max solver;
* :mod:`.stochastic`: max-probability, expected distance and budgets on MDPs and games;
* :mod:`.reference`: dict-of-networkx product and value iteration (a baseline for tests and benchmarks).

A new objective is a module with an :class:`Objective` subclass and one
:func:`register` line below.
"""

from quadlab.objectives.base import (
    CO_SAFE,
    PERSISTENT,
    Adversary,
    MissionClass,
    ModelKind,
    Objective,
    ObjectiveError,
    ObjectiveName,
    Solution,
    as_objective,
    objective_class,
    objective_names,
    register,
)
from quadlab.objectives.budget import Budget
from quadlab.objectives.expected_distance import ExpectedDistance
from quadlab.objectives.max_probability import MaxProbability
from quadlab.objectives.worst_case import WorstCase

register(WorstCase)
register(MaxProbability)
register(ExpectedDistance)
register(Budget)

__all__ = [
    "CO_SAFE", "PERSISTENT", "Adversary", "Budget", "ExpectedDistance", "MaxProbability", "MissionClass", "ModelKind", "Objective",
    "ObjectiveError", "ObjectiveName", "Solution", "WorstCase", "as_objective", "objective_class", "objective_names",
    "register",
]
