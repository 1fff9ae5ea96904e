"""The team options of ``synthesize`` and ``run``: ``--team``, ``--team-separation``, ``--cost``,
rounds in ``--observe``, and the team's text and JSON output."""

from __future__ import annotations

import json

from quadlab.cli._common import UsageError, escape, say
from quadlab.controller.team_control import move_text

__all__ = ["is_team", "move_text", "one_vehicle_rounds", "parse_rounds", "refuse_unguaranteed", "round_lines", "team_args",
           "team_kwargs", "team_lines", "team_run", "team_synthesize"]


def team_args(q) -> None:
    from quadlab.environment.team_fields import COSTS

    q.add_argument("--team", metavar="V@R,...", help="the team: vehicle@initial-region, comma-separated (e.g. q1@r5,q2@r3)")
    q.add_argument("--team-separation", type=float, metavar="M",
                   help="least distance (m) between two legs of a round, and a leg and a holding vehicle "
                        "(default: the file's, else 2 x (radius + safety margin); 0: off)")
    q.add_argument("--cost", choices=COSTS, help="a round's cost: the sum of its legs (default) or its longest leg")


def team_kwargs(args) -> dict:
    """``synthesize``'s team keywords from the options (none when not given)."""
    out = {}
    for key in ("team", "team_separation", "cost"):
        value = getattr(args, key, None)
        if value is not None:
            out[key] = value
    return out


def is_team(s) -> bool:
    """A synthesis of two or more vehicles (a team of one is today's synthesis)."""
    from quadlab.team_synthesis import TeamSynthesis

    return isinstance(s, TeamSynthesis)


def parse_rounds(text: str) -> list[dict[str, str]]:
    """``--observe q1=base,q2=rwd3/q1=rwd2/...``: per round, VEHICLE=PROP for the vehicles that arrive."""
    rounds = []
    for k, part in enumerate(text.split("/")):
        obs: dict[str, str] = {}
        for item in (p.strip() for p in part.split(",")):
            name, eq, prop = item.partition("=")
            if not eq or not name.strip() or not prop.strip():
                raise UsageError(f"--observe: round {k + 1}: expected VEHICLE=PROPERTY, got {item!r}")
            if name.strip() in obs:
                raise UsageError(f"--observe: round {k + 1}: vehicle {name.strip()!r} observed twice")
            obs[name.strip()] = prop.strip()
        rounds.append(obs)
    return rounds


def one_vehicle_rounds(text: str, s) -> list[str]:
    """Rounds for a team of one: today's list of observations (the vehicle flies every round)."""
    name = s.team[0].name if getattr(s, "team", None) else "q1"
    out = []
    for k, obs in enumerate(parse_rounds(text)):
        if set(obs) != {name}:
            raise UsageError(f"--observe: round {k + 1}: the team is {name} alone; got {', '.join(sorted(obs))}")
        out.append(obs[name])
    return out


def refuse_unguaranteed(s, consequence: str) -> None:
    """One line (status 2) if the objective needs a guarantee and no joint policy gives one."""
    if s.objective.needs_guarantee and not s.minmax_policy.realizable:
        raise UsageError(f"{escape(s.environment.source)}: no joint policy guarantees the mission (J* = infinity); "
                         f"{consequence}")



def team_lines(s, sizes: dict) -> list[str]:
    """The team and the size of its structure, as ``synthesize`` prints them."""
    z = sizes["team"]
    return [f"team: {', '.join(f'{v.name}@{v.initial_region}' for v in s.team)} (cost: {s.cost}, separation "
            f"{s.structure.separation:g} m{', vehicles interchangeable' if s.structure.symmetric else ''})",
            f"team structure: {z['states']} states over {z['positions']} joint positions, {z['transitions']} transitions"]


def round_lines(out: dict) -> list[str]:
    """A team run's rounds and routes (its ``to_dict()``: ``rounds`` and ``regions``)."""
    lines = []
    for k, rnd in enumerate(out["rounds"]):
        parts = [f"{v} at {x['region']}" + (f" observes {x['observe']}" if x["observe"] is not None else " holds")
                 for v, x in rnd.items()]
        lines.append(f"{k:>3}  " + ", ".join(parts))
    lines += [f"{v}: {' -> '.join(regions)}" for v, regions in out["regions"].items()]
    return lines


def team_synthesize(s, args, exports) -> int:
    from quadlab.controller.team_exports import export_team_files

    if exports:
        if s.objective.needs_guarantee and not s.minmax_policy.realizable:
            raise UsageError(f"{escape(s.environment.source)}: no joint policy guarantees the mission (J* = infinity); nothing exported")
        export_team_files(s.control_automaton, **{kind: path for path, kind, _ in exports})
    d = s.summary()
    if args.json:
        print(json.dumps(d, indent=2))
        return 0
    z = d["sizes"]
    key = "worst_case_makespan" if s.cost == "makespan" else "worst_case_distance"
    what = "makespan" if s.cost == "makespan" else "distance"
    lines = [f"mission: {s.formula}", f"acceptance: {s.acceptance}", *team_lines(s, z),
             f"A: {z['fsa']['states']} states, {z['fsa']['transitions']} transitions",
             f"P: {z['product']['states']} states, {z['product']['transitions']} transitions",
             f"value iteration: {s.minmax_policy.iterations} iterations"]
    if s.minmax_policy.realizable:
        lines.append(f"worst-case {what} J* = {d[key]:.3f} m")
        fa = d["first_action"]
        lines.append("the mission is accepted at the start: nothing to fly" if fa is None else f"first round: {move_text(fa)}")
    else:
        lines.append("no joint policy guarantees the mission (J* = infinity)")
    if s.stochastic is not None:  # a solver beyond the min-max policy ran
        ed = "infinite" if d["expected_distance"] is None else f"{d['expected_distance']:.3f} m"
        lines.append(f"objective: {s.objective} (model: {s.model}): probability of acceptance {d['probability']:.6f}, "
                     f"expected distance {ed}")
        if s.objective.takes_budget:
            lines.append(f"budget D = {d['budget']} m: probability within budget {d['probability_within_budget']:.6f}")
    lines += [f"{what} written to {path} (format quadlab-team-control-automaton-1)" for path, _, what in exports]
    say("\n".join(lines))
    return 0


def team_run(s, args, observe: str | None) -> int:
    from quadlab.controller.team_control import TeamObservationError

    C = s.control_automaton
    if args.sample is not None:
        run = C.run(choose=C.sampler(args.sample))
    else:
        if s.objective.needs_guarantee and not s.minmax_policy.realizable:
            raise UsageError(f"{escape(s.environment.source)}: no joint policy guarantees the mission (J* = infinity); nothing to run")
        if observe is not None and "=" not in observe:
            raise UsageError(f"--observe: a team of {len(s.team)} reads rounds VEHICLE=PROPERTY,.../..., got {observe!r}")
        if observe is None and not C.policy.realizable:  # the library's rule (TeamControlAutomaton.run), with the flags
            raise UsageError(f"{escape(s.environment.source)}: --adversary: the {s.objective} policy does not guarantee "
                             "the mission (its worst case is infinite), so the adversary's run may never end; "
                             "give --observe or --sample")
        try:
            run = C.run(parse_rounds(observe)) if observe is not None else C.run(adversary=True)
        except TeamObservationError as exc:
            raise UsageError(f"--observe: {exc}") from None
    out = run.to_dict()
    out["cost"] = s.cost
    out["total"] = round(run.cost, 9)
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    lines = round_lines(out)
    lines.append(f"{s.cost} {run.cost:.3f} m   accepted: {run.accepted}")
    say("\n".join(lines))
    return 0
