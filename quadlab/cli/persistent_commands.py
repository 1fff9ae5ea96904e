"""``quadlab synthesize`` and ``quadlab run`` on a persistent mission (runs that never end)."""

from __future__ import annotations

import json
import math

from quadlab.cli._common import UsageError, say, size_lines, state_limits
from quadlab.errors import UnrealizableError

__all__ = ["cycle_limit", "print_automaton", "run_output", "synthesize_output", "team_rounds"]


def _is_team(s) -> bool:
    """A persistent mission for two or more vehicles (a team of one is the single vehicle's)."""
    from quadlab.objectives.persistent.team_persistent import TeamPersistentSynthesis

    return isinstance(s, TeamPersistentSynthesis)


def team_rounds(s, text: str):
    """``--observe`` rounds (``q1=base,q2=rwd3/q1=rwd2/...``) for a persistent mission:
    a team's rounds, or a team of one's observations."""
    from quadlab.cli.team_commands import one_vehicle_rounds, parse_rounds

    return parse_rounds(text) if _is_team(s) else one_vehicle_rounds(text, s)


def _refuse_without_controller(s, consequence: str) -> None:
    if s.control_automaton is None:
        raise UnrealizableError(f"{s.environment.source}: no policy guarantees the mission {s.formula!r} "
                                   f"(worst-case gap = infinity); {consequence}. The environment's counter-strategy "
                                   f"(it keeps the run where the mission is lost):", s.witness().describe())


def cycle_limit(s, cycles):
    """``quadlab simulate --cycles N``: the control automaton as a flight that ends after N cycles."""
    from quadlab.controller.persistent_control import CycleLimit

    _refuse_without_controller(s, "nothing to fly")
    if cycles is None:
        raise UsageError("--cycles: the mission is persistent, so a flight never ends: give --cycles N (the number "
                         f"of times {s.optimise or 'the optimising proposition'} is shown after the start)")
    if s.control_automaton.pi is None:
        raise UsageError("--cycles: the mission has no recurrence conjunct G F g whose visits could be counted")
    return CycleLimit(s.control_automaton, cycles)


def synthesize_output(s, args, exports) -> int:
    from quadlab.controller.persistent_exports import export_files
    from quadlab.controller.team_exports import export_team_files

    team = _is_team(s)
    if exports:
        _refuse_without_controller(s, "nothing exported")
        (export_team_files if team else export_files)(s.control_automaton, **{kind: path for path, kind, _ in exports})
    d = s.summary()
    if args.json:
        print(json.dumps(d, indent=2))
        return 0
    sets = d["sizes"]["fsa"]["acceptance_sets"]
    lines = [f"mission: {s.formula}", f"mission class: persistent ({d['acceptance']} acceptance, "
             f"{sets} acceptance set{'s' if sets != 1 else ''})", *_size_lines(s, d["sizes"]),
             f"objective: {d['objective']} (model: {d['model']}, {d['solver_iterations']} solver rounds)"]
    if s.optimise is not None:
        lines.append(f"optimising proposition: {s.optimise}")
    if s.objective.needs_guarantee:  # the worst case: the guaranteed gap, or the counter-strategy
        if s.realizable:
            lines.append(f"worst-case gap = {s.worst_case_gap:.3f} m" + (f" ({s.cost})" if team else ""))
        else:
            lines.append("no policy guarantees the mission (worst-case gap = infinity); the environment can defeat "
                         "every policy:")
            lines.append(s.witness().describe())
    else:
        lines.append(f"probability of the mission {d['probability']:.6f}")
    for obs, a in s.first_actions.items():
        lines.append(f"first action if the start shows {obs}: {'none' if a is None else _move_text(a)}")
    lines += [f"{what} written to {path}" for path, _, what in exports]
    say("\n".join(lines))
    return 0


def _size_lines(s, sizes: dict) -> list[str]:
    """T (or the team's structure), B and P, as ``synthesize`` prints them."""
    sizes = {**sizes, "fsa": {k: v for k, v in sizes["fsa"].items() if k != "acceptance_sets"}}
    if not _is_team(s):
        return size_lines(sizes)
    from quadlab.cli.team_commands import team_lines

    return team_lines(s, sizes) + [f"{n}: {sizes[k]['states']} states, {sizes[k]['transitions']} transitions"
                                   for k, n in (("fsa", "B"), ("product", "P"))]


def _move_text(a) -> str:
    """A first move: ``r5 -> r3``, or per vehicle (``q1 -> r1, q2 holds``)."""
    from quadlab.cli.team_commands import move_text

    return move_text(a) if isinstance(a, dict) else " -> ".join(a)


def run_output(s, args, observations) -> int:
    _refuse_without_controller(s, "nothing to run")
    if observations is None and args.visits is None:
        raise UsageError(f"--visits: the mission is persistent, so a run never ends: give --visits N with "
                         f"{'--adversary' if args.adversary else '--sample'}")
    if observations is not None and args.visits is not None:
        raise UsageError("--visits: applies to --adversary and --sample; --observe is the prefix itself")
    team = _is_team(s)
    if team and observations is not None and not all(isinstance(o, dict) for o in observations):
        raise UsageError(f"--observe: a team of {len(s.team)} reads rounds VEHICLE=PROPERTY,.../..., got {args.observe!r}")
    run = _play(s, args, observations)
    out = run.to_dict()
    out["distance"] = round(out["distance"], 9)
    if team:
        out["cost"], out["total"] = s.cost, out["distance"]
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    if team:
        return _team_text(s, run, out)
    lines = [f"{k:>3}  at {r:<6} observe {o}" for k, (r, o) in enumerate(run.history)]
    gaps = ", ".join(f"{g:.3f}" for g in run.gaps) or "none yet"
    lines.append(f"route: {' -> '.join(run.regions)}   distance {run.distance:.3f} m")
    lines.append(f"the mission is persistent: a finite prefix is never accepted; "
                 f"gaps of {s.optimise} so far (m): {gaps}" if s.optimise is not None else
                 "the mission is persistent: a finite prefix is never accepted")
    if math.isfinite(s.worst_case_gap):
        lines.append(f"worst-case gap guaranteed: {s.worst_case_gap:.3f} m")
    say("\n".join(lines))
    return 0


def _play(s, args, observations):
    """The run ``quadlab run`` asks for: the given prefix, a sampled run or the adversary's."""
    from quadlab.controller.control_automaton import ObservationError

    C = s.control_automaton
    try:
        if observations is not None:
            return C.run(observations)
        if args.sample is not None:
            return s.sample_run(args.sample, visits=args.visits)
        return C.run(adversary=True, visits=args.visits)
    except ObservationError as exc:
        raise UsageError(f"--observe: {exc}") from None


def _team_text(s, run, out) -> int:
    from quadlab.cli.team_commands import round_lines

    gaps = ", ".join(f"{g:.3f}" for g in run.gaps) or "none yet"
    lines = round_lines(out) + [f"{s.cost} {run.distance:.3f} m; the mission is persistent: a finite prefix is never "
                                f"accepted" + (f"; gaps of {s.optimise} so far (m): {gaps}" if s.optimise else "")]
    if math.isfinite(s.worst_case_gap):
        lines.append(f"worst-case gap guaranteed: {s.worst_case_gap:.3f} m ({s.cost})")
    say("\n".join(lines))
    return 0


def refuse_tight(args) -> None:
    """``--acceptance tight`` means nothing for an infinite-word automaton."""
    if getattr(args, "acceptance", "informative") == "tight":
        raise UsageError("--acceptance: tight acceptance is for co-safe (scLTL) missions; this mission is persistent "
                         "(its runs never end), so it has a Büchi automaton")


def print_automaton(mission, args, props) -> None:
    """``quadlab automaton`` on a persistent mission: the Büchi automaton in the format asked for."""
    from quadlab.spec.buchi import buchi_from_mission, format_table, to_dot, to_hoa, to_json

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
