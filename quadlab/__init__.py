"""quadlab: temporal-logic missions for a quadrotor in a nondeterministic environment.

An implementation of Ulusoy, Marrazzo, Oikonomopoulos, Hunter and Belta,
"Temporal Logic Control for an Autonomous Quadrotor in a Nondeterministic
Environment", ICRA 2013.  One package per stage of the paper, data flowing
one way:

=========================  ====================================================
``environment``            the environment ``(b, R, O, Pi, ~)`` (Sec. II)
``abstraction``            configuration spaces, visibility graphs, ``E``, ``T``
                           (Sec. III-A, Def. III.1)
``spec``                   missions (``spec.scltl``) and their automaton ``A``
                           (``spec.automaton``, Def. III.2)
``structure``, ``product`` the one transition structure; ``P = T x A`` (III.3)
``objectives``             what a policy optimises: the min-max value iteration
                           (III-B), probabilities, expected distance, budgets
``controller``             ``C`` (Def. III.4), its runs, verification, exports
``synthesis``              Sec. III in one call
``simulation``             the Drake closed loop (Sec. IV; imports pydrake)
``campaign``               many flights on Dask, the Parquet dataset, reports
``viz``                    the figures and the notebooks' helpers (matplotlib)
``case_study``             the paper's Sec. V end to end
``io``, ``errors``         file reading and atomic writing; the user's errors
``cli``                    the ``quadlab`` command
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

__version__ = "0.5.0"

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
