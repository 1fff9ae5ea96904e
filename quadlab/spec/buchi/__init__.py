"""Persistent missions: the fragment beyond scLTL and its deterministic Büchi automaton.

==================  ==========================================================
``fragment``        :func:`classify`: co-safe (scLTL) or persistent, else an error
``buchi_automaton`` :class:`BuchiAutomaton`, :func:`buchi_from_formula`
``buchi_formats``   the terminal table, DOT, JSON, HOA v1
==================  ==========================================================

A run is an infinite word, one letter per visit (the property shown), under
the standard LTL semantics on infinite words
(:func:`quadlab.spec.scltl.evaluate_lasso` evaluates it on lassos).
"""

from quadlab.spec.buchi.buchi_automaton import BuchiAutomaton, buchi_from_formula, buchi_from_mission
from quadlab.spec.buchi.buchi_formats import format_table, to_dot, to_hoa, to_json
from quadlab.spec.buchi.fragment import FRAGMENT, Mission, classify, is_propositional, mission_key

__all__ = [
    "FRAGMENT",
    "BuchiAutomaton",
    "Mission",
    "buchi_from_formula",
    "buchi_from_mission",
    "classify",
    "format_table",
    "is_propositional",
    "mission_key",
    "to_dot",
    "to_hoa",
    "to_json",
]
