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
"""

from __future__ import annotations

import argparse
import sys

from . import campaign, flight, graph, synthesis
from ._common import EXIT_USAGE, UsageError

__all__ = ["build_parser", "main", "UsageError", "EXIT_USAGE"]

_GROUPS = (graph, synthesis, flight, campaign)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="quadlab", description="Temporal-logic missions for a quadrotor (Ulusoy et al., ICRA 2013).")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for group in _GROUPS:
        group.register(sub)
    return p


def main(argv=None) -> int:
    from ..environment import EnvironmentFileError
    from ..scltl import FormulaError

    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except FormulaError as exc:
        lines = exc.pretty().splitlines() if hasattr(exc, "pretty") else [str(exc)]
        print(f"quadlab: {lines[0]}", file=sys.stderr)
        for line in lines[1:]:
            print(line, file=sys.stderr)
        return EXIT_USAGE
    except (EnvironmentFileError, UsageError) as exc:
        print(f"quadlab: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except ValueError as exc:
        print(f"quadlab: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except BrokenPipeError:  # pragma: no cover
        return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
