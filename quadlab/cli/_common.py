"""What every sub-command shares: the user-error type, argument parsing helpers,
the mission options and the synthesis call."""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

EXIT_USAGE = 2


class UsageError(Exception):
    """A user error to report on one line with status 2."""


def parse_props(text: str | None) -> list[str] | None:
    if text is None:
        return None
    props = [p.strip() for p in text.split(",") if p.strip()]
    if not props:
        raise UsageError("--props: give a comma-separated list of propositions")
    return props


def parse_observations(text: str) -> list[str]:
    obs = [p.strip() for p in text.split(",")]
    if not obs or any(not o for o in obs):
        raise UsageError(f"--observe: expected a comma-separated list of properties, got {text!r}")
    return obs


def check_writable(path):
    p = Path(path)
    if p.parent and not p.parent.exists():
        raise UsageError(f"{path}: the folder {p.parent} does not exist")


def synthesize_from_args(args):
    from ..synthesis import UnknownAtomsWarning, synthesize

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", UnknownAtomsWarning)
        s = synthesize(args.env, args.formula, acceptance=args.acceptance, alphabet=args.alphabet, strict=args.strict,
                       objective=getattr(args, "objective", "worst-case"), budget=getattr(args, "budget", None),
                       budget_resolution=getattr(args, "budget_resolution", None))
    for w in caught:
        if issubclass(w.category, UnknownAtomsWarning):
            print(f"warning: {w.message}", file=sys.stderr)
    return s


def mission_args(q):
    """The options every command that synthesises a mission takes."""
    q.add_argument("env")
    q.add_argument("--formula", help="scLTL mission (default: the file's 'mission')")
    q.add_argument("--acceptance", choices=["informative", "tight"], default="informative")
    q.add_argument("--alphabet", choices=["singleton", "powerset"], default="singleton",
                   help="letters of the automaton (the policy is the same; powerset is larger)")
    q.add_argument("--strict", action="store_true", help="unknown propositions are an error, not a warning")


def objective_args(q):
    """``--objective``, ``--budget`` and ``--budget-resolution`` (issue 9)."""
    from ..synthesis import OBJECTIVES

    q.add_argument("--objective", choices=OBJECTIVES, default="worst-case",
                   help="what the policy optimises (default: the paper's worst case)")
    q.add_argument("--budget", type=float, metavar="D", help="distance budget in metres (with --objective budget only)")
    q.add_argument("--budget-resolution", type=float, metavar="DELTA",
                   help="discretise distances to DELTA metres (edges rounded up, D down); default: exact")
