"""What a policy optimises, and the solvers behind it (Sec. III-B and beyond).

* :mod:`.minmax`: the paper's value iteration and the exact min-max solver;
* :mod:`.stochastic`: max-probability, expected distance and budgets on MDPs and games;
* :mod:`.reference`: dict-of-networkx product and value iteration (a baseline for tests and benchmarks).
"""
