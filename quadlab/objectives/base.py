"""What an objective is: the :class:`Objective` base class and the registry of names.

An objective is a value (``WorstCase()``, ``MaxProbability()``,
``ExpectedDistance()``, ``Budget(6.0)``) that knows, in its own module,
everything the rest of quadlab needs to ask about it:

* :meth:`Objective.check_model`: whether it applies to a model kind
  (``"nondeterministic"``, ``"mdp"``, ``"game"``) and a mission class
  (``"co-safe"`` or ``"persistent"``: :attr:`Objective.mission_classes`);
* its solver for each mission class it has: :meth:`Objective.solve` on the
  product of a co-safe mission, given the paper's min-max policy and the model
  kind, returning a :class:`Solution` (the solver's result and the policy the
  control automaton runs); :meth:`Objective.solve_persistent` on the product
  ``T x B`` of a persistent mission (:mod:`quadlab.objectives.persistent`);
* :attr:`Objective.adversary`: how the adversarial regions play in a sampled
  run of ``C`` (:func:`quadlab.objectives.stochastic.sampling.chooser`);
* :meth:`Objective.storm_property`: its Storm property;
* :meth:`Objective.summary_fields`: its own keys of ``Synthesis.summary()``;
* :meth:`Objective.flight_refusal`: why its policy cannot be flown, if it cannot.

Names are normalised once, at the boundary (:func:`as_objective`, called by
:func:`quadlab.synthesize`, the campaign file and the command line); inside,
objectives are objects.  Adding an objective is one module with a subclass and
one :func:`register` line in :mod:`quadlab.objectives`.

Examples
--------
>>> from quadlab.objectives import Budget, as_objective
>>> as_objective("max-probability")
MaxProbability()
>>> as_objective("budget", budget=6, budget_resolution=0.5)
Budget(6.0, method='discretised', resolution=0.5)
>>> as_objective("fastest")
Traceback (most recent call last):
...
quadlab.errors.ObjectiveError: objective: 'fastest' is not one of worst-case, max-probability, expected-distance, budget
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar, Literal, get_args

from quadlab.errors import ObjectiveError

if TYPE_CHECKING:  # pragma: no cover
    import numpy as np

    from quadlab.controller.control_automaton import ControlAutomaton
    from quadlab.objectives.minmax import Policy
    from quadlab.objectives.persistent.gap import GapSolution
    from quadlab.objectives.persistent.probability import ProbabilitySolution
    from quadlab.objectives.stochastic.solve import StochasticPolicy
    from quadlab.product import ProductAutomaton
    from quadlab.synthesis import Synthesis

__all__ = [
    "CO_SAFE", "PERSISTENT", "Adversary", "MissionClass", "ModelKind", "Objective", "ObjectiveError", "ObjectiveName",
    "Solution", "as_objective", "objective_class", "objective_names", "register",
]

#: The objectives' names, as the command line, the campaign file and the JSON spell them.
ObjectiveName = Literal["worst-case", "max-probability", "expected-distance", "budget"]
#: What an environment file describes (:attr:`quadlab.Environment.model`).
ModelKind = Literal["nondeterministic", "mdp", "game"]
#: The class of a mission; the solvers of an objective are chosen by it.
MissionClass = Literal["co-safe", "persistent"]
#: The two mission classes, as every synthesis carries them (``mission_class``): a
#: finite flight satisfies a co-safe mission; a persistent one's runs never end.
CO_SAFE: MissionClass = "co-safe"
PERSISTENT: MissionClass = "persistent"
#: What a mission of each class is, as a refusal says it.
_MISSION_CLASS_MEANING: dict[str, str] = {
    "co-safe": "a finite flight satisfies it",
    "persistent": "its runs never end and are never accepted after finitely many visits",
}
#: How an adversarial region plays in a sampled run of ``C``: the min-max
#: adversary (``ControlAutomaton.worst_observation``), or the successor the
#: solver's adversary picks, which minimises the probability or maximises the
#: expected distance.
Adversary = Literal["worst-observation", "minimise", "maximise"]



@dataclass(frozen=True)
class Solution:
    """What an objective's solver returns.

    ``stochastic`` is the solver's result (a
    :class:`~quadlab.objectives.stochastic.solve.StochasticPolicy`; None for the
    worst case on a nondeterministic model, where the min-max policy is all),
    ``policy`` the :class:`~quadlab.objectives.minmax.Policy` that the control
    automaton runs, ``iterations`` the solver's iterations (the JSON's
    ``solver_iterations``).
    """

    stochastic: StochasticPolicy | None
    policy: Policy
    iterations: int


class Objective(ABC):
    """What a policy optimises (one subclass per objective, each in its own module)."""

    #: the objective's name (the ``--objective`` value and the JSON's ``objective``)
    name: ClassVar[ObjectiveName]
    #: how the adversarial regions play in a sampled run of ``C``
    adversary: ClassVar[Adversary] = "minimise"
    #: the mission must be guaranteed (J* finite) for its policy to be run, exported or flown
    needs_guarantee: ClassVar[bool] = False
    #: it takes a distance budget (``budget``, ``budget_resolution``; the campaign's ``budget`` axis)
    takes_budget: ClassVar[bool] = False
    #: the model kinds and mission classes it applies to
    models: ClassVar[tuple[ModelKind, ...]] = get_args(ModelKind)
    mission_classes: ClassVar[tuple[MissionClass, ...]] = ("co-safe",)
    #: what it measures, as the refusal of a mission class it lacks says it (None: nothing more to say)
    measures: ClassVar[str | None] = None

    # ------------------------------------------------------------------ identity
    def __repr__(self) -> str:
        return f"{type(self).__name__}()"

    def __eq__(self, other: object) -> bool:
        return type(other) is type(self) and repr(other) == repr(self)

    def __hash__(self) -> int:
        return hash(repr(self))

    def __str__(self) -> str:
        return self.name

    @classmethod
    def from_parameters(cls, *, budget: float | None = None, budget_resolution: float | None = None) -> Objective:
        """The objective of ``synthesize(objective=NAME, budget=..., budget_resolution=...)``;
        the budget's parameters are refused by the objectives that have none."""
        if budget is not None:
            raise ObjectiveError.naming("{budget}: a budget applies only to {objective} budget, not to {name}",
                                        ("budget", "objective"), name=cls.name)
        if budget_resolution is not None:
            raise ObjectiveError.naming("{budget_resolution}: applies only to {objective} budget, not to {name}",
                                        ("budget_resolution", "objective"), name=cls.name)
        return cls()

    # ------------------------------------------------------------------ what the rest of quadlab asks
    def check_model(self, model: ModelKind, mission_class: MissionClass = "co-safe") -> None:
        """Raise :class:`ObjectiveError` unless the objective applies to a model of
        this kind and a mission of this class."""
        if model not in self.models:
            raise ObjectiveError.naming("{objective}: {name} does not apply to a {model} model", ("objective",),
                                        name=self.name, model=model)
        if mission_class not in self.mission_classes:
            raise self._class_refusal(mission_class)

    def _class_refusal(self, mission_class: str) -> ObjectiveError:
        """The error for a mission of a class the objective does not apply to:
        what it measures, what such a mission is, and the objectives that apply."""
        does = f"measures {self.measures}" if self.measures else f"does not apply to {mission_class} missions"
        fits = " or ".join(n for n, c in _REGISTRY.items() if mission_class in c.mission_classes) or "none"
        return ObjectiveError.naming("{objective}: {name} {does}; this mission is {mission_class} ({meaning}), "
                                     "so use {fits}", ("objective",), name=self.name, does=does,
                                     mission_class=mission_class, meaning=_MISSION_CLASS_MEANING.get(mission_class, ""),
                                     fits=fits)

    @abstractmethod
    def solve(self, P: ProductAutomaton, minmax: Policy, *, model: ModelKind,
              mission_class: MissionClass = "co-safe") -> Solution:
        """The objective's solution on the product ``P`` of a ``model`` environment
        and a co-safe mission; ``minmax`` is the paper's min-max policy on ``P``
        (value iteration), which every objective has.  A persistent mission has
        its own solver (:meth:`solve_persistent`)."""

    def solve_persistent(self, P: ProductAutomaton, sets: np.ndarray, alive: np.ndarray,
                         pi: int | None) -> GapSolution | ProbabilitySolution:
        """The objective's solution of a persistent mission (mission class
        ``"persistent"``) on the product ``P = T x B`` of its Büchi automaton:
        ``sets`` are the acceptance sets as masks over the product states,
        ``alive`` the states off the rejecting sink, ``pi`` the acceptance set of
        the optimising proposition (None: the mission has no recurrence).  The
        objectives without ``"persistent"`` in :attr:`mission_classes` refuse."""
        raise self._class_refusal("persistent")

    def first_moves(self, C: ControlAutomaton) -> dict[str, Any]:
        """``{"first_action": move}``: the first move of ``C`` when every initial
        observation leads to the same one; otherwise ``first_action`` is None and
        ``first_actions`` gives the move per initial observation."""
        moves = {C.label(int(q)): C.output(int(q)) for q in C.product.initial}
        unique = set(moves.values())
        first = unique.pop() if len(unique) == 1 else None
        return {"first_action": first} if first is not None else {"first_action": None, "first_actions": moves}

    def _solution_of(self, sp: StochasticPolicy) -> Solution:
        """The :class:`Solution` of a solver's result: ``C`` runs the policy ``sp``
        chooses, with no move where acceptance has probability 0
        (:func:`~quadlab.objectives.stochastic.sampling.objective_policy`)."""
        from quadlab.objectives.stochastic.sampling import objective_policy

        return Solution(sp, objective_policy(sp, self), int(sp.iterations))

    def storm_property(self) -> str:
        """The objective's property in Storm's syntax, on the PRISM model of
        :func:`quadlab.objectives.stochastic.storm.to_prism`."""
        raise ObjectiveError.naming("{objective}: {name} has no Storm property", ("objective",), name=self.name)

    def storm_terms(self, slot_weight: np.ndarray) -> tuple[str, np.ndarray | None]:
        """``(property, weights)`` of the Storm check of a structure with these slot
        weights: the property, and the rewards to write instead of the weights (None: the weights)."""
        return self.storm_property(), None

    #: Storm's result is read at the initial state only
    storm_only_initial: ClassVar[bool] = False

    def keyword_arguments(self) -> dict[str, Any]:
        """The ``synthesize`` keyword arguments that name this objective
        (``objective=NAME`` and, for a budget, ``budget`` and ``budget_resolution``)."""
        return {"objective": self.name}

    def summary_fields(self, s: Synthesis) -> dict[str, Any]:
        """The objective's own keys of ``Synthesis.summary()`` (none by default)."""
        return {}

    def flight_refusal(self, s: Synthesis) -> str | None:
        """Why the synthesis ``s`` of this objective cannot be flown (None: it can).

        The one rule for ``quadlab simulate`` and campaigns: the policy ``C`` runs
        must have a move from some initial state (or the mission is accepted
        there), and the objective's own condition holds (:meth:`_refusal`)."""
        C = s.control_automaton
        initial = [int(q) for q in C.product.initial]
        if not any(int(C.policy.slot[q]) >= 0 or bool(C.product.final[q]) for q in initial):
            return "the policy has no move from any initial state; nothing to fly"
        return self._refusal(s)

    def _refusal(self, s: Synthesis) -> str | None:
        """The objective's condition for flying: a probability above 0."""
        if s.probability <= 0:
            return f"the mission is accepted with probability 0 under the {self.name} policy; nothing to fly"
        return None


# --------------------------------------------------------------------------- the registry

_REGISTRY: dict[str, type[Objective]] = {}


def register(cls: type[Objective]) -> type[Objective]:
    """Register an objective class under its ``name`` (usable as a decorator)."""
    _REGISTRY[cls.name] = cls
    return cls


def objective_names() -> tuple[str, ...]:
    """The registered names, in registration order (the first is the default)."""
    return tuple(_REGISTRY)


def objective_class(name: str) -> type[Objective]:
    """The class registered under ``name``; :class:`ObjectiveError` if none is."""
    cls = _REGISTRY.get(name) if isinstance(name, str) else None
    if cls is None:
        raise ObjectiveError.naming("{objective}: {given} is not one of {names}", ("objective",), given=repr(name),
                                    names=", ".join(_REGISTRY))
    return cls


def as_objective(objective: Objective | str, *, budget: float | None = None,
                 budget_resolution: float | None = None) -> Objective:
    """The objective object for ``objective``: an :class:`Objective` as given, or
    a registered name with its parameters (``budget``, ``budget_resolution`` for
    ``"budget"``, refused elsewhere)."""
    if isinstance(objective, Objective):
        if budget is not None or budget_resolution is not None:
            parameter = "budget" if budget is not None else "budget_resolution"
            raise ObjectiveError.naming("{" + parameter + "}: give the budget in the objective ({given}), not beside it",
                                        (parameter,), given=repr(objective))
        return objective
    return objective_class(objective).from_parameters(budget=budget, budget_resolution=budget_resolution)

