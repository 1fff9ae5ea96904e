"""``quadlab automaton`` on a persistent mission: the Büchi automaton in the format asked for."""

from __future__ import annotations

import json

from quadlab.cli._common import UsageError, say, state_limits
from quadlab.spec.buchi.automaton import buchi_from_mission
from quadlab.spec.buchi.formats import format_table, to_dot, to_hoa, to_json
from quadlab.spec.buchi.fragment import Mission

__all__ = ["print_automaton", "refuse_tight"]


def refuse_tight(args) -> None:
    """``--acceptance tight`` means nothing for an infinite-word automaton."""
    if getattr(args, "acceptance", "informative") == "tight":
        raise UsageError("--acceptance: tight acceptance is for co-safe (scLTL) missions; this mission is persistent "
                         "(its runs never end), so it has a Büchi automaton")


def print_automaton(mission: Mission, args, props) -> None:
    refuse_tight(args)
    B = buchi_from_mission(mission, props, args.alphabet, **state_limits(args))
    if args.format == "json":
        print(json.dumps(to_json(B), indent=2))
    elif args.format == "dot":
        print(to_dot(B))
    elif args.format == "hoa":
        print(to_hoa(B))
    else:
        say(format_table(B))
