"""quadlab: temporal-logic missions for a quadrotor in a nondeterministic environment.

An implementation of Ulusoy, Marrazzo, Oikonomopoulos, Hunter and Belta,
"Temporal Logic Control for an Autonomous Quadrotor in a Nondeterministic
Environment", ICRA 2013.  One module per step of the paper:

=========================  ====================================================
``environment``            the environment ``(b, R, O, Pi, ~)`` (Sec. II)
``environment_graph``      configuration spaces, visibility graphs, ``E`` (III-A)
``transition_system``      ``T`` (Def. III.1)
``scltl``, ``automaton``   missions and their automaton ``A`` (Def. III.2)
``product``                ``P = T x A`` (Def. III.3)
``policy``                 value iteration and the exact min-max solver (III-B)
``control_automaton``      ``C`` (Def. III.4), its runs and their verification
``exports``                ``C`` as a Matlab/Octave function, a Python module, JSON
``simulation``             the Drake closed loop (Sec. IV; imports pydrake)
``plotting``               the figures
=========================  ====================================================

The discrete core imports without Drake.
"""

from quadlab.spec.automaton import FSA, fsa_from_formula
from quadlab.controller.control_automaton import ControlAutomaton, verify
from quadlab.environment.definition import Environment, EnvironmentFileError, load_environment
from quadlab.abstraction.environment_graph import configuration_space, edge_path, environment_graph, visibility_graph
from quadlab.objectives.minmax import Policy, solve_exact, value_iteration
from quadlab.product import ProductAutomaton, product
from quadlab.spec.scltl import FormulaError, parse
from quadlab.synthesis import Synthesis, synthesize
from quadlab.abstraction.transition_system import TransitionSystem, transition_system

__version__ = "0.2.0"

__all__ = [
    "ControlAutomaton",
    "Environment",
    "EnvironmentFileError",
    "FSA",
    "FormulaError",
    "Policy",
    "ProductAutomaton",
    "Synthesis",
    "TransitionSystem",
    "configuration_space",
    "edge_path",
    "environment_graph",
    "fsa_from_formula",
    "load_environment",
    "parse",
    "product",
    "solve_exact",
    "synthesize",
    "transition_system",
    "value_iteration",
    "verify",
    "visibility_graph",
]
