"""``quadlab automaton``, ``synthesize`` and ``run``: A (Def. III.2), the policy
(Sec. III-B) and the control automaton C (Def. III.4)."""

from __future__ import annotations

import json

from quadlab.cli import persistent_commands
from quadlab.cli._common import (
    UsageError,
    automaton_args,
    check_outputs,
    limit_args,
    mission_args,
    objective_args,
    parse_observations,
    parse_props,
    positive_int,
    refuse_unrealizable,
    say,
    size_lines,
    state_limits,
    synthesize_from_args,
    warn,
)
from quadlab.cli.team_commands import is_team, one_vehicle_rounds, team_args, team_run, team_synthesize
from quadlab.objectives import PERSISTENT

#: What ``quadlab automaton --format`` prints.
FORMATS = ("table", "dot", "hoa", "json")


def register(sub) -> None:
    a = sub.add_parser("automaton", help="the minimal automaton of an scLTL formula")
    a.add_argument("formula")
    a.add_argument("--props", help="comma-separated propositions (default: the formula's atoms)")
    automaton_args(a)
    a.add_argument("--format", choices=FORMATS, default=FORMATS[0])
    limit_args(a, environment=False)
    a.set_defaults(func=cmd_automaton)

    s = sub.add_parser("synthesize", help="the optimal satisfying policy (value iteration on T x A)")
    mission_args(s)
    objective_args(s)
    s.add_argument("--json", action="store_true")
    s.add_argument("--export-matlab", metavar="FILE.m")
    s.add_argument("--export-json", metavar="FILE.json")
    s.add_argument("--export-python", metavar="FILE.py")
    team_args(s)
    s.set_defaults(func=cmd_synthesize)

    r = sub.add_parser("run", help="run the control automaton on observations")
    mission_args(r)
    objective_args(r)
    grp = r.add_mutually_exclusive_group(required=True)
    grp.add_argument("--observe", help="properties observed at each visited region, the initial first")
    grp.add_argument("--adversary", action="store_true", help="the environment picks the worst property")
    grp.add_argument("--sample", type=int, metavar="SEED",
                     help="draw probabilistic regions' properties (seeded); adversarial ones play the objective's adversary")
    r.add_argument("--visits", type=positive_int, metavar="N",
                   help="persistent missions: play N visits (observations, the initial one included)")
    r.add_argument("--json", action="store_true")
    team_args(r)
    r.set_defaults(func=cmd_run)


def cmd_automaton(args) -> int:
    from quadlab.spec.automaton import fsa_from_formula, format_table, to_dot, to_hoa, to_json
    from quadlab.spec.scltl import check_co_safe, parse, unknown_atoms

    props = parse_props(args.props)
    if _persistent_automaton(args, props):
        return 0
    fsa = fsa_from_formula(args.formula, props=props, alphabet=args.alphabet, acceptance=args.acceptance,
                           **state_limits(args))
    if props is not None:
        missing = unknown_atoms(check_co_safe(parse(args.formula)), props)
        if missing:
            warn(f"the formula names {', '.join(missing)}, which --props does not list; "
                 f"{'it is' if len(missing) == 1 else 'they are'} always false")
    if args.format == "json":
        print(json.dumps(to_json(fsa), indent=2))
    elif args.format == "dot":
        print(to_dot(fsa), end="")
    elif args.format == "hoa":
        print(to_hoa(fsa), end="")
    else:
        say(format_table(fsa))
        _report_modes(args.formula, fsa)
    return 0


def _persistent_automaton(args, props) -> bool:
    """Print the Büchi automaton if the formula is a persistent mission (True), else do nothing."""
    from quadlab.spec.buchi import classify
    from quadlab.cli.persistent_commands import print_automaton

    mission = classify(args.formula)
    if mission.persistent:
        print_automaton(mission, args, props)
    return mission.persistent


def _report_modes(formula, fsa):
    """Say whether the tight automaton accepts earlier than the informative one."""
    from quadlab.spec.automaton import compare_acceptance

    # a formula without atoms (true, false) has no props: the comparison takes its own (none)
    say(compare_acceptance(formula, props=fsa.props or None, alphabet=fsa.alphabet_kind).summary())


def cmd_synthesize(args) -> int:
    from quadlab.controller.exports import export_files

    check_outputs(export_matlab=args.export_matlab, export_json=args.export_json, export_python=args.export_python)
    exports = [(args.export_matlab, "matlab", "Matlab function"), (args.export_json, "json", "JSON"),
               (args.export_python, "python", "Python module")]
    exports = [(path, fn, what) for path, fn, what in exports if path is not None]
    s = synthesize_from_args(args)
    if s.mission_class == PERSISTENT:
        return persistent_commands.synthesize_output(s, args, exports)
    if is_team(s):
        return team_synthesize(s, args, exports)
    if exports:
        refuse_unrealizable(s, "nothing exported")
        export_files(s.control_automaton, **{kind: path for path, kind, _ in exports})
    if args.json:
        print(json.dumps(s.summary(), indent=2))
        return 0
    lines = []
    if s.acceptance == "tight":
        _report_modes(s.formula, s.fsa)
    mu = s.minmax_policy
    lines += [f"mission: {s.formula}", f"acceptance: {s.acceptance}", *size_lines(s.sizes()),
              f"value iteration: {mu.iterations} iterations"]
    if mu.realizable:
        lines.append(f"worst-case distance J* = {mu.worst_case:.3f} m")
        if s.first_action is None and all(s.control_automaton.product.final[int(q)] for q in s.product.initial):
            lines.append("the mission is accepted at the start: nothing to fly")
        elif s.first_action is None:
            lines.append("no first action: the policy's first move depends on what the start shows, or it has none")
        else:
            lines.append(f"first action: {s.first_action[0]} -> {s.first_action[1]}")
    else:
        lines.append("no policy guarantees the mission (J* = infinity); the environment can defeat every policy:")
        lines.append(s.witness().describe())
    if s.stochastic is not None:  # a solver beyond the min-max policy ran
        lines += _objective_lines(s)
    lines += [f"{what} written to {path}" for path, _, what in exports]
    say("\n".join(lines))
    return 0


def _objective_lines(s) -> list[str]:
    """The objective's figures, for the text output of ``synthesize``."""
    d = s.summary()
    ed = "infinite" if d["expected_distance"] is None else f"{d['expected_distance']:.3f} m"
    lines = [f"objective: {d['objective']} (model: {d['model']}, {d['solver_iterations']} solver iterations)"]
    if "probability_within_budget" in d:
        res = "exact" if d["budget_resolution"] is None else f"discretised to {d['budget_resolution']} m"
        lines.append(f"budget D = {d['budget']} m ({res}): probability within budget {d['probability_within_budget']:.6f}")
    lines.append(f"probability of acceptance {d['probability']:.6f}, expected distance {ed}")
    if "reason" in d:
        lines.append(d["reason"])
    if s.policy is not s.minmax_policy:  # C runs the objective's own policy
        if d["first_action"]:
            lines.append(f"first action: {d['first_action'][0]} -> {d['first_action'][1]}")
        else:
            for obs, a in d.get("first_actions", {}).items():
                lines.append(f"first action if the start shows {obs}: {'none' if a is None else ' -> '.join(a)}")
    return lines


def cmd_run(args) -> int:
    from quadlab.controller.control_automaton import ObservationError

    rounds = args.observe is not None and ("=" in args.observe or "/" in args.observe)  # a team's rounds
    observations = parse_observations(args.observe) if args.observe is not None and not rounds else None
    if args.sample is not None and args.sample < 0:
        raise UsageError(f"--sample: the seed must be a whole number >= 0, got {args.sample}")
    s = synthesize_from_args(args)
    if is_team(s):
        return team_run(s, args, args.observe)
    if s.mission_class == PERSISTENT:
        if rounds:
            observations = persistent_commands.team_rounds(s, args.observe)
        return persistent_commands.run_output(s, args, observations)
    if args.visits is not None:
        raise UsageError("--visits: applies to persistent missions (runs that never end); this mission is co-safe")
    if rounds:
        observations = one_vehicle_rounds(args.observe, s)
    C = s.control_automaton
    refuse_unrealizable(s, "nothing to run")
    if args.sample is not None:
        run = s.sample_run(args.sample)
    else:
        try:
            run = C.run(observations) if observations is not None else C.run(adversary=True)
        except ObservationError as exc:
            raise UsageError(f"--observe: {exc}") from None
    out = run.to_dict()
    out["distance"] = round(out["distance"], 9)
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        lines = [f"{k:>3}  at {r:<6} observe {o}" for k, (r, o) in enumerate(run.history)]
        lines.append(f"route: {' -> '.join(run.regions)}   distance {run.distance:.3f} m   accepted: {run.accepted}")
        say("\n".join(lines))
    return 0
