"""The ``quadlab`` command.

Sub-commands follow the paper's pipeline::

    quadlab graph ENV                 # E (Sec. III-A)
    quadlab automaton FORMULA         # A (Def. III.2)
    quadlab synthesize ENV            # T, P, value iteration, mu* (Sec. III-B)
    quadlab run ENV --observe ...     # the control automaton C (Def. III.4)
    quadlab simulate ENV ...          # the closed loop in Drake (Sec. IV)
    quadlab mission                   # the paper's case study end to end
    quadlab campaign SPEC --out DIR   # many flights on a Dask cluster

One module per group of sub-commands; each has a ``register(sub)`` that adds its
parsers.  Bad input (files, fields, formulas, observations) ends with status 2
and one line on stderr.

Exit status: 0 success; 1 a flight that did not accept the mission; 2 a user
error (any :class:`quadlab.errors.InputError`, argparse errors included): the
first line of stderr is ``quadlab: MESSAGE`` naming the file and field, the
option or the formula position, with control characters escaped; 70 a bug in
quadlab: the traceback and how to report it.
"""

from __future__ import annotations

import sys
import traceback

from quadlab.cli import (
    campaign_commands,
    case_study_commands,
    flight_commands,
    graph_commands,
    synthesis_commands,
)
from quadlab.cli._common import EXIT_BUG, EXIT_INTERRUPTED, EXIT_USAGE, ArgumentParser, UsageError, escape_lines, message_of

__all__ = ["build_parser", "main", "UsageError", "EXIT_USAGE", "EXIT_BUG"]

_GROUPS = (graph_commands, synthesis_commands, flight_commands, case_study_commands, campaign_commands)

BUG_REPORT = ("quadlab: this is a bug in quadlab, not a problem with your input. Please report it to the quadlab "
              "developers with the command line, the traceback above and the input files.")


def build_parser() -> ArgumentParser:
    p = ArgumentParser(prog="quadlab", description="Temporal-logic missions for a quadrotor (Ulusoy et al., ICRA 2013).")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for group in _GROUPS:
        group.register(sub)
    return p


def report_input_error(exc, file=None) -> None:
    """Print a user error: ``quadlab: `` and its first line, then any further
    lines (a formula with a caret under the position, a counter-strategy), all
    escaped for the terminal."""
    file = sys.stderr if file is None else file
    text = exc.pretty() if callable(getattr(exc, "pretty", None)) else message_of(exc)
    lines = escape_lines(text) or [""]
    details = getattr(exc, "details", None)
    if details:
        lines += escape_lines(details)
    print(f"quadlab: {lines[0]}", file=file)
    for line in lines[1:]:
        print(line, file=file)


def main(argv=None) -> int:
    """Run the command with ``argv`` (default: ``sys.argv[1:]``) and return its
    exit status: 0, 1 (a failed flight), 2 (the user's error), 70 (a bug) or
    130 (Ctrl-C).  No ``Exception`` escapes it."""
    from quadlab.errors import InputError

    try:
        args = build_parser().parse_args(argv)
        return args.func(args)
    except InputError as exc:
        report_input_error(exc)
        return EXIT_USAGE
    except SystemExit as exc:  # --help (status 0); nothing else exits from inside
        return exc.code if isinstance(exc.code, int) else 0
    except BrokenPipeError:  # the reader went away (| head): no more output, no error
        _silence_stdout()
        return 0
    except KeyboardInterrupt:
        print("quadlab: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception:
        # a traceback may quote input too: escaped like every other message
        print("\n".join(escape_lines(traceback.format_exc().rstrip("\n"))), file=sys.stderr)
        print(BUG_REPORT, file=sys.stderr)
        return EXIT_BUG


def _silence_stdout() -> None:
    """Point stdout at /dev/null, so that the interpreter's final flush does not
    report the broken pipe again."""
    import os

    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError, AttributeError):  # stdout is not a real file (a test's capture)
        pass


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
