"""The solvers of the probabilistic objectives on MDP and stochastic-game products.

They read a :class:`quadlab.structure.TransitionStructure` through its solvers'
view, :class:`quadlab.structure.Arrays`.

* :mod:`.attractors`: attractors, probability-0 and almost-sure sets;
* :mod:`.evaluate`: exact evaluation of fixed strategies, the adversary's best response;
* :mod:`.solve`: max-probability and expected-distance policies;
* :mod:`.components`: the solvers of the MDP objectives block by block (strongly connected components in topological order);
* :mod:`._kernels`: their compiled (numba) Gauss-Seidel sweeps, attractor and shortest paths, loaded on first use;
* :mod:`.budget_product`: the product augmented with the distance spent, and the budget policy;
* :mod:`.sampling`: the policy the control automaton runs, and sampled runs;
* :mod:`.storm`: the PRISM model and Storm's values, for the tests.
"""

from quadlab.objectives.stochastic.solve import StochasticPolicy, evaluate_policy, expected_distance, max_probability

__all__ = ["StochasticPolicy", "evaluate_policy", "expected_distance", "max_probability"]
