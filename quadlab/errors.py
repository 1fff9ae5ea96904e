"""Every error quadlab raises for the user's input, in one place.

Every error caused by input (a file, a field, an option, a formula, an
observation, a target path) is an :class:`InputError`: its message is one line
that names where the problem is, and the error carries it as an attribute
(``field``, ``parameter`` or ``position``).  The ``quadlab`` command reports it
as ``quadlab: MESSAGE`` with status 2.  Any other exception is a bug in
quadlab, reported with its traceback and status 70.

The library's messages name the parameters of its functions (``budget``); an
error made with :meth:`InputError.naming` can render its message with other
names for them, which is how the command line shows its flags (``--budget``)
from one table (``quadlab.cli._common.OPTIONS``).

The classes, by stage (each is importable from the module that raises it too):

=========================  ====================================================
:class:`InputFileError`    a bad input file (``EnvironmentFileError``: an environment)
:class:`FormulaError`      a formula (``NotCoSafeError``: not co-safe)
:class:`AutomatonTooLarge` an automaton over its state limit
:class:`GraphError`        an environment graph that does not fit the environment
:class:`ObjectiveError`    an unknown objective or misplaced budget (``BudgetError``: a bad budget)
:class:`UnrealizableError` no policy guarantees the mission: nothing exported, run or flown
:class:`ObservationError`  observations that the control automaton (or the flight) cannot take
:class:`FlightConfigError` a bad simulation setting
:class:`CampaignSpecError` a bad campaign file (``CampaignError``: a campaign that cannot start; ``DatasetError``: a tampered dataset)
:class:`OutputError`       a file that cannot be written where asked
:class:`UsageError`        a bad command line
=========================  ====================================================

Examples
--------
>>> from quadlab.errors import InputError, ObjectiveError, OutputError
>>> issubclass(OutputError, InputError)
True
>>> err = ObjectiveError.naming("{budget}: needs {objective} budget", ("budget", "objective"))
>>> str(err), err.parameter, err.message_with({"budget": "--budget", "objective": "--objective"})
('budget: needs objective budget', 'budget', '--budget: needs --objective budget')
"""

from __future__ import annotations

import string
from collections.abc import Mapping, Sequence
from typing import Any

__all__ = [
    "AutomatonTooLarge", "BudgetError", "CampaignError", "CampaignSpecError", "DatasetError", "EnvironmentFileError", "FlightConfigError",
    "FormulaError", "GraphError", "InputError", "InputFileError", "NotCoSafeError", "ObjectiveError", "ObservationError",
    "OutputError", "UnrealizableError", "UsageError",
]


class InputError(ValueError):
    """Bad input, reported in one line (status 2 from the command).

    Attributes
    ----------
    parameter : the function parameter (or command option) the message names, if any.
    field : the field of a file the message names, if any.
    position : the 0-based position in a formula the message names, if any.
    """

    parameter: str | None = None
    field: str | None = None
    position: int | None = None
    #: How the library writes a parameter where its bare name would not do
    #: (``resume`` -> ``resume=True``); the default is the name itself.
    library_names: Mapping[str, str] = {}
    _template: tuple[str, tuple[str, ...], dict[str, Any]] | None = None

    def __init__(self, message: str = "", *, parameter: str | None = None, field: str | None = None,
                 position: int | None = None):
        super().__init__(message)
        if parameter is not None:
            self.parameter = parameter
        if field is not None:
            self.field = field
        if position is not None:
            self.position = position

    @classmethod
    def naming(cls, template: str, parameters: Sequence[str], **values: Any):
        """An error whose message names ``parameters``: ``template`` has a
        ``{name}`` for each of them and a ``{key}`` for each of ``values``
        (inserted as given, never parsed as a template).  The first parameter is
        the error's ``parameter``."""
        names = tuple(parameters)
        exc = cls(_render(template, names, cls.library_names, values), parameter=names[0] if names else None)
        exc._template = (template, names, dict(values))
        return exc

    def message_with(self, names: Mapping[str, str]) -> str:
        """The message with each parameter it names written as ``names`` says
        (e.g. the command's flags); the message itself for other errors."""
        if self._template is None:
            return str(self)
        template, parameters, values = self._template
        return _render(template, parameters, {**self.library_names, **names}, values)

    @classmethod
    def worded(cls, template: str, **values: Any):
        """:meth:`naming` with every ``{name}`` of ``template`` that is not among
        ``values`` taken as a parameter."""
        fields = [f for _, f, _, _ in string.Formatter().parse(template) if f]
        return cls.naming(template, [f for f in dict.fromkeys(fields) if f not in values], **values)


def _render(template: str, parameters: tuple[str, ...], names: Mapping[str, str], values: dict[str, Any]) -> str:
    return template.format(**{p: names.get(p, p) for p in parameters}, **values)


# --------------------------------------------------------------------------- files


class InputFileError(InputError):
    """A bad input file; the one-line message names the file and where in it.

    Examples
    --------
    >>> str(InputFileError("x.yaml", "line 3, column 1", "invalid YAML: found a tab"))
    'x.yaml: line 3, column 1: invalid YAML: found a tab'
    """

    def __init__(self, source: str, field_path: str, message: str):
        self.source = source
        self.message = message
        where = f"{source}: {field_path}" if field_path else source
        super().__init__(f"{where}: {message}", field=field_path)

    def __reduce__(self):
        return type(self), (self.source, self.field, self.message)


class EnvironmentFileError(InputFileError):
    """Bad environment input; the one-line message names the file and the field.

    Examples
    --------
    >>> err = EnvironmentFileError("data/x.yaml", "regions[2].polygon", "polygon is self-intersecting")
    >>> str(err), err.field
    ('data/x.yaml: regions[2].polygon: polygon is self-intersecting', 'regions[2].polygon')
    """


class OutputError(InputError):
    """A file cannot be written where asked; the message names it."""


# --------------------------------------------------------------------------- missions


class FormulaError(InputError):
    """A formula that cannot be used, with the offending source position.

    Parameters
    ----------
    formula : str
        The formula text.
    position : int
        0-based offset (column) into ``formula``.
    message : str
        What is wrong, without the position.
    length : int, optional
        How many characters the offending part spans (for :meth:`pretty`).

    Examples
    --------
    >>> from quadlab.spec.scltl import parse
    >>> try:
    ...     parse("(a & b c")
    ... except FormulaError as err:
    ...     print(err)
    ...     print(err.pretty())
    formula position 7: expected ')'
    formula position 7: expected ')'
        (a & b c
               ^
    """

    position: int

    def __init__(self, formula: str, position: int, message: str, length: int = 1):
        from quadlab.spec.scltl.formula import printable

        self.formula = formula
        self.message = message
        self.length = max(1, length)
        super().__init__(f"formula position {position}: {printable(message)}", position=position)

    def __reduce__(self):
        return type(self), (self.formula, self.position, self.message, self.length)

    def pretty(self) -> str:
        """The message, the formula line and a caret under the position.

        Control characters in the line are shown escaped (``\\x1b``), and the
        caret moves with them so that it stays under the offending part.

        Examples
        --------
        >>> print(FormulaError("F a\\x1b[2J #", 8, "unexpected character '#'").pretty())
        formula position 8: unexpected character '#'
            F a\\x1b[2J #
                       ^
        """
        from quadlab.spec.scltl.formula import printable

        text = self.formula
        start = text.rfind("\n", 0, self.position) + 1
        end = text.find("\n", self.position)
        end = len(text) if end < 0 else end
        raw = text[start:end].replace("\t", " ")
        col = max(0, self.position - start)
        width = max(1, min(self.length, len(raw) - col))
        line, before = printable(raw), len(printable(raw[:col]))
        width = max(1, len(printable(raw[col:col + width])))
        marker = " " * before + "^" + "~" * (width - 1)
        return f"{self}\n    {line}\n    {marker}"


class NotCoSafeError(FormulaError):
    """A formula that is not syntactically co-safe after negation normal form.

    Besides the :class:`FormulaError` attributes it has

    * ``subformula``: the source text of the subformula that becomes a ``G``
      or ``R`` in negation normal form (``position`` is where it starts);
    * ``operator``: ``'G'`` or ``'R'``, what it becomes;
    * ``negation``: position of the ``!`` or ``->`` whose negation turned an
      ``F``/``U`` into ``G``/``R`` (``None`` when it was written as ``G``).
    """

    def __init__(self, formula: str, position: int, message: str, *, subformula: str,
                 operator: str, negation: int | None):
        super().__init__(formula, position, message, length=len(subformula))
        self.subformula = subformula
        self.operator = operator
        self.negation = negation

    def __reduce__(self):
        return _not_co_safe, (self.formula, self.position, self.message, self.subformula, self.operator, self.negation)


def _not_co_safe(formula, position, message, subformula, operator, negation):
    return NotCoSafeError(formula, position, message, subformula=subformula, operator=operator, negation=negation)


class AutomatonTooLarge(InputError):
    """The automaton of a formula would exceed a size limit (one line naming it;
    ``parameter`` is the limit's, ``max_states``)."""


# --------------------------------------------------------------------------- the pipeline


class GraphError(InputError):
    """An environment graph ``E`` that does not fit the environment."""


class ObjectiveError(InputError):
    """An unknown objective, or a budget given where it does not belong (or missing)."""


class BudgetError(ObjectiveError):
    """A budget or resolution that cannot be used (one line, naming the parameter)."""


class UnrealizableError(InputError):
    """No policy guarantees the mission (J* = infinity): nothing is exported, run or flown.

    ``details`` holds, where known, the environment's counter-strategy
    (``Synthesis.witness().describe()``), which the command prints after the
    one-line message.
    """

    def __init__(self, message: str, details: str | None = None):
        super().__init__(message)
        self.details = details

    def __reduce__(self):
        return type(self), (str(self), self.details)

    @classmethod
    def check(cls, s, consequence: str) -> None:
        """Raise for the synthesis ``s`` of an objective that needs a guarantee
        (the paper's worst case) if no policy guarantees its mission;
        ``consequence`` says what is not done (e.g. "nothing exported").  The
        probabilistic objectives have a policy without that guarantee, so they pass."""
        if s.objective.needs_guarantee and not s.minmax_policy.realizable:
            raise cls(f"{s.environment.source}: no policy guarantees the mission {s.formula!r} (J* = infinity); "
                      f"{consequence}. The environment's counter-strategy:", s.witness().describe())


class ObservationError(InputError):
    """Observations that the control automaton cannot accept, or that a flight
    of it cannot be made with."""


class FlightConfigError(InputError):
    """A bad simulation setting; the message names the field, and so does ``field``.

    Its message names the field either as the subject (``mocap.dropout must be
    <= 0.99, got 2``: made with ``field=``) or as a label (``gust: expected
    START,DURATION,FX,FY, got '1,2'``: made with :meth:`at`, whose ``reason`` is
    the text after the label).  :meth:`message_with` shows it for the option
    that sets the field, from a table such as the command's
    (``quadlab.cli._common.OPTIONS``).

    Examples
    --------
    >>> err = FlightConfigError.at("gust", "expected START,DURATION,FX,FY, got '1,2'")
    >>> str(err), err.field, err.message_with({"gust": "--gust"})
    ("gust: expected START,DURATION,FX,FY, got '1,2'", 'gust', "--gust: expected START,DURATION,FX,FY, got '1,2'")
    >>> FlightConfigError("mocap.dropout must be <= 0.99, got 2", field="mocap.dropout").message_with(
    ...     {"mocap.dropout": "--dropout"})
    '--dropout: mocap.dropout must be <= 0.99, got 2'
    """

    #: The text after the field's label, for an error made with :meth:`at`.
    reason: str | None = None

    @classmethod
    def at(cls, field: str, reason: str) -> FlightConfigError:
        """The error ``FIELD: REASON``, about ``field``."""
        exc = cls(f"{field}: {reason}", field=field)
        exc.reason = reason
        return exc

    def message_with(self, names: Mapping[str, str]) -> str:
        """The message for the option that sets ``field`` if ``names`` has one
        (``--gust: REASON``, ``--dropout: mocap.dropout must ...``), else the message."""
        if self.field is None or self.field not in names:
            return super().message_with(names)
        return f"{names[self.field]}: {self if self.reason is None else self.reason}"

    def __reduce__(self):
        return _flight_config_error, (str(self), self.field, self.reason)


def _flight_config_error(message, field, reason):
    exc = FlightConfigError(message, field=field)
    exc.reason = reason
    return exc


class CampaignSpecError(InputError):
    """A bad campaign file; the message names the file and the field."""


class CampaignError(InputError):
    """A campaign that cannot start (output folder, resume, cluster address).

    Made with :meth:`InputError.worded`, its message names the library's
    parameters (``resume=True``); the command shows its options (``--resume``).
    """

    library_names = {"resume": "resume=True"}


class DatasetError(InputError):
    """A campaign dataset that quadlab did not write (a tampered or foreign
    part file); the message names the file."""


class UsageError(InputError):
    """A user error of the command line, reported on one line with status 2.

    ``details`` (optional) are further lines printed after the message, e.g.
    the environment's counter-strategy when an export is refused.
    """

    def __init__(self, message: str, details: str | None = None):
        super().__init__(message)
        self.details = details

    def __reduce__(self):
        return type(self), (str(self), self.details)
