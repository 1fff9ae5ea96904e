"""What every sub-command shares: exit codes, the user-error type, the one
escaping helper for echoed text, argument parsing helpers, the mission and
size options, and the synthesis call."""

from __future__ import annotations

import argparse
import contextlib
import sys
import warnings

from quadlab.errors import InputError, UnrealizableError, UsageError

EXIT_OK = 0
EXIT_FAILED = 1  # a flight that did not accept the mission, or failed a check
EXIT_USAGE = 2  # the user's input: a file, a field, an option, a formula
EXIT_BUG = 70  # EX_SOFTWARE: an exception quadlab did not expect
EXIT_INTERRUPTED = 130  # Ctrl-C

#: The one table from the library's parameter names to the command's options:
#: a library message that names a parameter (``InputError.naming``) is shown
#: with the option instead (``budget: ...`` -> ``--budget: ...``), and so is a
#: flight setting's field (``FlightConfigError.field``: ``gust: ...`` -> ``--gust: ...``,
#: ``mocap.dropout must ...`` -> ``--dropout: mocap.dropout must ...``).
OPTIONS = {"objective": "--objective", "budget": "--budget", "max_states": "--max-states", "resume": "--resume",
           "limit": "--limit", "scheduler": "--scheduler", "workers": "--workers", "out": "--out",
           "team": "--team", "team_separation": "--team-separation", "cost": "--cost", "optimise": "--optimise",
           "visits": "--visits",
           # the FlightConfig fields that ``quadlab simulate``'s options set
           "mocap.noise_std": "--noise", "mocap.dropout": "--dropout", "mocap.latency": "--latency", "gust": "--gust",
           "seed": "--seed", "max_time": "--max-time", "profile.cruise_speed": "--speed", "fidelity": "--fidelity",
           "sensing": "--sensing", "camera_noise": "--camera-noise", "camera_resolution": "--camera-resolution"}


def message_of(exc: InputError) -> str:
    """A user error's message as the command shows it: the options for the parameters (:data:`OPTIONS`)."""
    return exc.message_with(OPTIONS)



# --------------------------------------------------------------------------
# Terminal safety: the one place that escapes text echoed back to the user
# --------------------------------------------------------------------------
def _escape_char(ch: str) -> str:
    o = ord(ch)
    if ch == "\t":
        return "\\t"
    if ch == "\r":
        return "\\r"
    if ch == "\n":
        return "\\n"
    if o < 0x100:
        return f"\\x{o:02x}"
    if o < 0x10000:
        return f"\\u{o:04x}"
    return f"\\U{o:08x}"


def escape(text) -> str:
    """``text`` with every character that is not printable (controls, format
    characters such as bidi overrides, line and paragraph separators, spaces
    other than ' ', surrogates, unassigned code points) written as a
    Python-style escape, so that nothing echoed back
    (a formula, a name, a path, an option value) can drive the terminal.

    Examples
    --------
    >>> escape("F rwd1\\x1b[2J")
    'F rwd1\\\\x1b[2J'
    >>> escape("r\\u00e9gion \\u2028 end")
    'région \\\\u2028 end'
    """
    text = str(text)
    if text.isprintable():  # the common case, and fast
        return text
    return "".join(ch if ch.isprintable() else _escape_char(ch) for ch in text)


def escape_lines(text) -> list[str]:
    """Split a (possibly multi-line) message into lines and escape each."""
    return [escape(line) for line in str(text).split("\n")]


def say(text="", file=None) -> None:
    """Print human-readable output with :func:`escape` applied line by line."""
    print("\n".join(escape_lines(text)), file=sys.stdout if file is None else file)


def warn(text) -> None:
    """A warning on stderr; it starts ``quadlab: `` like an error, so the first
    line of stderr always names the program."""
    say(f"quadlab: warning: {text}", file=sys.stderr)


# --------------------------------------------------------------------------
# argparse: errors are UsageErrors, reported by main() like any other
# --------------------------------------------------------------------------
class ArgumentParser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors are :class:`UsageError` (status 2,
    one line ``quadlab: ...`` ending with the pointer to ``--help``) instead of
    a usage dump and ``sys.exit``."""

    def error(self, message):
        where = f"{self.prog.removeprefix('quadlab ')}: " if self.prog != "quadlab" else ""
        raise UsageError(f"{where}{message} (see '{self.prog} --help')")


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1 (digits only, at most 18 of them)."""
    t = text.strip()
    if not t.isdigit() or len(t) > 18 or int(t) < 1:
        raise argparse.ArgumentTypeError(f"expected a positive whole number, got {text!r}")
    return int(t)


def parse_props(text: str | None) -> list[str] | None:
    """``--props``: the comma-separated list as given (the automaton validates
    the names); an empty entry is an error, not silently dropped."""
    if text is None:
        return None
    props = [p.strip() for p in text.split(",")]
    if not text.strip() or any(not p for p in props):
        raise UsageError(f"--props: expected a comma-separated list of propositions, got {text!r}")
    return props


def parse_observations(text: str) -> list[str]:
    """``--observe``: one property per visited region; empty entries (and an
    empty option) are errors."""
    obs = [p.strip() for p in text.split(",")]
    if not text.strip() or any(not o for o in obs):
        raise UsageError(f"--observe: expected a comma-separated list of properties, got {text!r}")
    return obs


def parse_choices(option: str, text: str, choices) -> list[str]:
    """A comma-separated list of values from ``choices`` (e.g. ``--controllers``):
    at least one, none empty, none unknown, no repeats."""
    items = [p.strip() for p in text.split(",")]
    if not text.strip() or any(not p for p in items):
        raise UsageError(f"{option}: expected a comma-separated list of {', '.join(choices)}, got {text!r}")
    for item in items:
        if item not in choices:
            raise UsageError(f"{option}: unknown value {item!r}; choose from {', '.join(choices)}")
    if len(set(items)) != len(items):
        raise UsageError(f"{option}: {text!r} names a value twice")
    return items


def check_outputs(**targets) -> None:
    """Check every requested output file (``option=path``, None when not
    requested) before any long work; the error names the file.  ``figure``
    must also name an image format that can be written."""
    from quadlab.io.writing import check_figure_path, check_output_path

    for option, path in targets.items():
        if path is None:
            continue
        if str(path) == "":
            raise UsageError(f"--{option.replace('_', '-')}: expected a file name, got an empty string")
        (check_figure_path if option == "figure" else check_output_path)(path)


# --------------------------------------------------------------------------
# The options shared by the commands that load environments / build automata
# --------------------------------------------------------------------------
def limit_args(q, environment: bool = True, automaton: bool = True) -> None:
    """``--max-input-bytes`` and ``--max-states``, with the library's limits as defaults."""
    if environment:
        from quadlab.io.reading import DEFAULT_MAX_INPUT_BYTES

        q.add_argument("--max-input-bytes", type=positive_int, default=DEFAULT_MAX_INPUT_BYTES, metavar="N",
                       help="largest environment file read, in bytes (default: %(default)s)")
    if automaton:
        from quadlab.spec.automaton import DEFAULT_MAX_STATES

        q.add_argument("--max-states", type=positive_int, default=DEFAULT_MAX_STATES, metavar="N",
                       help="largest automaton built, in states (default: %(default)s)")


def input_limits(args) -> dict:
    """``load_environment``'s keyword arguments from ``--max-input-bytes``."""
    return {"max_bytes": args.max_input_bytes}


def state_limits(args) -> dict:
    """``fsa_from_formula``'s (and ``synthesize``'s) keyword arguments from ``--max-states``."""
    return {"max_states": args.max_states}


def automaton_args(q) -> None:
    from quadlab.spec.automaton import ACCEPTANCE_MODES, ALPHABETS

    q.add_argument("--acceptance", choices=ACCEPTANCE_MODES, default=ACCEPTANCE_MODES[0])
    q.add_argument("--alphabet", choices=ALPHABETS, default=ALPHABETS[0],
                   help="letters of the automaton (the policy is the same; powerset is larger)")


def mission_args(q) -> None:
    """The options every command that synthesises a mission takes."""
    q.add_argument("env")
    q.add_argument("--formula", help="scLTL mission (default: the file's 'mission')")
    automaton_args(q)
    q.add_argument("--strict", action="store_true", help="unknown propositions are an error, not a warning")
    q.add_argument("--optimise", metavar="G", help="persistent missions: the g of the recurrence G F g whose gaps "
                   "worst-case minimises (default: the file's 'optimise', else the first)")
    limit_args(q)



def load_environment_from_args(args, path=None):
    from quadlab.environment.definition import load_environment

    return load_environment(args.env if path is None else path, **input_limits(args))


@contextlib.contextmanager
def reported_warnings():
    """Print the library's warnings about the user's input (formula atoms that
    no region shows, a perception table ignored) as ``quadlab: warning: ...``
    lines, escaped; pass every other warning on once, after the recording block
    has ended (re-emitting it inside the block would record it again, for ever)."""
    from quadlab.synthesis import PerceptionIgnoredWarning, UnknownAtomsWarning

    caught: list = []
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", UnknownAtomsWarning)
            warnings.simplefilter("always", PerceptionIgnoredWarning)
            yield
    finally:  # outside the recording: a warning passed on is not recorded again (it looped)
        seen = set()
        for w in caught:
            if issubclass(w.category, (UnknownAtomsWarning, PerceptionIgnoredWarning)):
                warn(w.message)
            elif (key := (str(w.message), w.category)) not in seen:
                seen.add(key)
                warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)


def synthesize_from_args(args, env=None):
    from quadlab.cli.team_commands import team_kwargs
    from quadlab.synthesis import synthesize

    if env is None:
        env = load_environment_from_args(args)
    with reported_warnings():
        return synthesize(env, args.formula, acceptance=args.acceptance, alphabet=args.alphabet, strict=args.strict,
                          objective=getattr(args, "objective", "worst-case"), budget=getattr(args, "budget", None),
                          budget_resolution=getattr(args, "budget_resolution", None),
                          optimise=getattr(args, "optimise", None), sensing=getattr(args, "sensing", "projector"),
                          **state_limits(args), **team_kwargs(args))


def size_lines(sizes: dict) -> list[str]:
    """T, A and P in one line each (``Synthesis.sizes()``), the one place they are printed."""
    names = {"ts": "T", "fsa": "A", "product": "P"}
    return [f"{names[k]}: {sizes[k]['states']} states, {sizes[k]['transitions']} transitions" for k in names]


def refuse_unrealizable(s, consequence: str) -> None:
    """A one-line error and the environment's counter-strategy, if the objective
    needs a guarantee and no policy guarantees the mission
    (:class:`quadlab.errors.UnrealizableError`)."""
    UnrealizableError.check(s, consequence)


def refuse_unflyable(s) -> None:
    """A one-line error if the synthesis cannot be flown (``Synthesis.flight_refusal``,
    the rule campaigns follow too); for an unrealizable worst case, with the
    environment's counter-strategy."""
    reason = s.flight_refusal()
    if reason is not None:
        refuse_unrealizable(s, "nothing to fly")
        raise UsageError(f"{s.environment.source}: {reason}")


def objective_args(q) -> None:
    """``--objective``, ``--budget`` and ``--budget-resolution``."""
    from quadlab.objectives import objective_names

    names = objective_names()
    q.add_argument("--objective", choices=names, default=names[0],
                   help="what the policy optimises (default: the paper's worst case)")
    q.add_argument("--budget", type=float, metavar="D", help="distance budget in metres (with --objective budget only)")
    q.add_argument("--budget-resolution", type=float, metavar="DELTA",
                   help="discretise distances to DELTA metres (edges rounded up, D down); default: exact")
