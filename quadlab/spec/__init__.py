"""Missions: formulas and their automata (Sec. II, Def. III.2).

* :mod:`.scltl`: the parser, negation normal form, co-safety check and lasso semantics;
* :mod:`.automaton`: the deterministic automaton ``A`` and its formats (table, DOT, HOA, JSON).
"""
