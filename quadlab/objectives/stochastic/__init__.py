"""Probabilistic environments (issue 9): MDP and stochastic-game products.

* :mod:`.structure`: the generic transition structure as the solvers read it;
* :mod:`.graph`: attractors, probability-0 and almost-sure sets;
* :mod:`.evaluate`: exact evaluation of fixed strategies, the adversary's best response;
* :mod:`.components`: MDPs solved component by component (SCCs in topological order);
* :mod:`.solve`: max-probability and expected-distance policies;
* :mod:`.budget`: the product augmented with the distance spent, and the budget objective.
"""

from quadlab.objectives.stochastic.solve import StochasticPolicy, evaluate_policy, expected_distance, max_probability

__all__ = ["StochasticPolicy", "evaluate_policy", "expected_distance", "max_probability"]
