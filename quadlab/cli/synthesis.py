"""``quadlab automaton``, ``synthesize`` and ``run``: A (Def. III.2), the policy
(Sec. III-B) and the control automaton C (Def. III.4)."""

from __future__ import annotations

import json

from ._common import UsageError, check_writable, mission_args, parse_observations, parse_props, synthesize_from_args


def register(sub) -> None:
    a = sub.add_parser("automaton", help="the minimal automaton of an scLTL formula")
    a.add_argument("formula")
    a.add_argument("--props", help="comma-separated propositions (default: the formula's atoms)")
    a.add_argument("--alphabet", choices=["singleton", "powerset"], default="singleton")
    a.add_argument("--acceptance", choices=["informative", "tight"], default="informative")
    a.add_argument("--format", choices=["table", "dot", "hoa", "json"], default="table")
    a.set_defaults(func=cmd_automaton)

    s = sub.add_parser("synthesize", help="the optimal satisfying policy (value iteration on T x A)")
    mission_args(s)
    s.add_argument("--json", action="store_true")
    s.add_argument("--export-matlab", metavar="FILE.m")
    s.add_argument("--export-json", metavar="FILE.json")
    s.add_argument("--export-python", metavar="FILE.py")
    s.set_defaults(func=cmd_synthesize)

    r = sub.add_parser("run", help="run the control automaton on observations")
    mission_args(r)
    grp = r.add_mutually_exclusive_group(required=True)
    grp.add_argument("--observe", help="properties observed at each visited region, the initial first")
    grp.add_argument("--adversary", action="store_true", help="the environment picks the worst property")
    r.add_argument("--json", action="store_true")
    r.set_defaults(func=cmd_run)


def cmd_automaton(args) -> int:
    from ..automaton import fsa_from_formula, format_table, to_dot, to_hoa, to_json

    fsa = fsa_from_formula(args.formula, props=parse_props(args.props), alphabet=args.alphabet, acceptance=args.acceptance)
    if args.format == "json":
        print(json.dumps(to_json(fsa), indent=2))
    elif args.format == "dot":
        print(to_dot(fsa), end="")
    elif args.format == "hoa":
        print(to_hoa(fsa), end="")
    else:
        print(format_table(fsa))
        _report_modes(args.formula, fsa)
    return 0


def _report_modes(formula, fsa):
    """Say whether the tight automaton accepts earlier than the informative one."""
    from ..automaton import compare_acceptance

    print(compare_acceptance(formula, props=fsa.props, alphabet=fsa.alphabet_kind).summary())


def cmd_synthesize(args) -> int:
    from ..exports import export_files

    s = synthesize_from_args(args)
    for path in (args.export_matlab, args.export_json, args.export_python):
        if path:
            check_writable(path)
    if args.export_matlab or args.export_json or args.export_python:
        export_files(s.control_automaton, matlab=args.export_matlab or None, json=args.export_json or None,
                     python=args.export_python or None)
    if args.json:
        print(json.dumps(s.summary(), indent=2))
        return 0
    sz = s.sizes()
    if s.acceptance == "tight":
        _report_modes(s.formula, s.fsa)
    print(f"mission: {s.formula}")
    print(f"acceptance: {s.acceptance}")
    print(f"T: {sz['ts']['states']} states, {sz['ts']['transitions']} transitions")
    print(f"A: {sz['fsa']['states']} states, {sz['fsa']['transitions']} transitions")
    print(f"P: {sz['product']['states']} states, {sz['product']['transitions']} transitions")
    print(f"value iteration: {s.policy.iterations} iterations")
    if s.policy.realizable:
        print(f"worst-case distance J* = {s.policy.worst_case:.3f} m")
        if s.first_action is None:
            print("the mission is accepted at the start: nothing to fly")
        else:
            print(f"first action: {s.first_action[0]} -> {s.first_action[1]}")
    else:
        print("no policy guarantees the mission (J* = infinity); the environment can defeat every policy:")
        print(s.witness().describe())
    for path, what in ((args.export_matlab, "Matlab function"), (args.export_json, "JSON"), (args.export_python, "Python module")):
        if path:
            print(f"{what} written to {path}")
    return 0


def cmd_run(args) -> int:
    from ..control_automaton import ObservationError

    s = synthesize_from_args(args)
    C = s.control_automaton
    if not s.policy.realizable:
        raise UsageError("no policy guarantees this mission (J* = infinity); see 'quadlab synthesize' for the witness")
    try:
        if args.observe:
            run = C.run(parse_observations(args.observe))
        else:
            run = C.run(adversary=True)
    except ObservationError as exc:
        raise UsageError(f"--observe: {exc}") from None
    out = run.to_dict()
    out["distance"] = round(out["distance"], 9)
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        for k, (r, o) in enumerate(run.history):
            print(f"{k:>3}  at {r:<6} observe {o}")
        print(f"route: {' -> '.join(run.regions)}   distance {run.distance:.3f} m   accepted: {run.accepted}")
    return 0
