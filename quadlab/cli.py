"""The ``quadlab`` command.

Sub-commands follow the paper's pipeline::

    quadlab graph ENV                 # E (Sec. III-A)
    quadlab automaton FORMULA         # A (Def. III.2)
    quadlab synthesize ENV            # T, P, value iteration, mu* (Sec. III-B)
    quadlab run ENV --observe ...     # the control automaton C (Def. III.4)
    quadlab simulate ENV ...          # the closed loop in Drake (Sec. IV)
    quadlab mission                   # the paper's case study end to end

Bad input (files, fields, formulas, observations) ends with status 2 and one
line on stderr.
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from pathlib import Path

EXIT_USAGE = 2


class UsageError(Exception):
    """A user error to report on one line with status 2."""


def _props(text: str | None) -> list[str] | None:
    if text is None:
        return None
    props = [p.strip() for p in text.split(",") if p.strip()]
    if not props:
        raise UsageError("--props: give a comma-separated list of propositions")
    return props


def _observations(text: str) -> list[str]:
    obs = [p.strip() for p in text.split(",")]
    if not obs or any(not o for o in obs):
        raise UsageError(f"--observe: expected a comma-separated list of properties, got {text!r}")
    return obs


# --------------------------------------------------------------------------- graph


def cmd_graph(args) -> int:
    from .environment import load_environment
    from .environment_graph import edge_path, environment_graph

    env = load_environment(args.env)
    E = environment_graph(env)
    if args.figure:
        _figure_graph(env, E, args.figure)
    if args.json:
        edges = []
        for u, v in _edges_in_file_order(env, E):
            d = E.edges[u, v]
            edges.append({"u": u, "v": v, "weight": round(d["weight"], 9), "path": [list(p) for p in edge_path(E, u, v)]})
        out = {
            "environment": env.name,
            "inflation": env.robot.inflation,
            "regions": list(env.region_ids),
            "edges": edges,
            "missing": [list(m) for m in E.graph["missing"]],
        }
        print(json.dumps(out, indent=2))
        return 0
    print(f"environment graph E of {env.name}: {len(env.regions)} regions, {E.number_of_edges()} edges, "
          f"inflation h = {env.robot.inflation:.3f} m")
    print(f"{'u':>6} {'v':>6} {'weight (m)':>11}  path")
    for u, v in _edges_in_file_order(env, E):
        path = edge_path(E, u, v)
        pts = " -> ".join(f"({x:.2f}, {y:.2f})" for x, y in path)
        print(f"{u:>6} {v:>6} {E.edges[u, v]['weight']:>11.4f}  {pts}")
    for u, v in E.graph["missing"]:
        print(f"{u:>6} {v:>6} {'none':>11}  (no path in the configuration space)")
    if args.figure:
        print(f"figure written to {args.figure}")
    return 0


def _edges_in_file_order(env, E):
    order = {r: k for k, r in enumerate(env.region_ids)}
    pairs = [tuple(sorted((u, v), key=order.__getitem__)) for u, v in E.edges()]
    return sorted(pairs, key=lambda p: (order[p[0]], order[p[1]]))


def _figure_graph(env, E, path):
    import matplotlib

    matplotlib.use("Agg")
    from .plotting import plot_environment_graph, save_figure

    _check_writable(path)
    save_figure(plot_environment_graph(env, E), path)


def _check_writable(path):
    p = Path(path)
    if p.parent and not p.parent.exists():
        raise UsageError(f"{path}: the folder {p.parent} does not exist")


# --------------------------------------------------------------------------- automaton


def cmd_automaton(args) -> int:
    from .automaton import fsa_from_formula, format_table, to_dot, to_hoa, to_json

    fsa = fsa_from_formula(args.formula, props=_props(args.props), alphabet=args.alphabet, acceptance=args.acceptance)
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
    from .automaton import compare_acceptance

    print(compare_acceptance(formula, props=fsa.props, alphabet=fsa.alphabet_kind).summary())


# --------------------------------------------------------------------------- synthesize


def _synthesize(args):
    from .synthesis import UnknownAtomsWarning, synthesize

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", UnknownAtomsWarning)
        s = synthesize(args.env, args.formula, acceptance=args.acceptance, alphabet=args.alphabet, strict=args.strict)
    for w in caught:
        if issubclass(w.category, UnknownAtomsWarning):
            print(f"warning: {w.message}", file=sys.stderr)
    return s


def cmd_synthesize(args) -> int:
    from .control_automaton import export_json, export_matlab, export_python

    s = _synthesize(args)
    for path in (args.export_matlab, args.export_json, args.export_python):
        if path:
            _check_writable(path)
    if args.export_matlab:
        export_matlab(s.control_automaton, args.export_matlab)
    if args.export_json:
        export_json(s.control_automaton, args.export_json)
    if args.export_python:
        export_python(s.control_automaton, args.export_python)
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


# --------------------------------------------------------------------------- run


def cmd_run(args) -> int:
    s = _synthesize(args)
    C = s.control_automaton
    if not s.policy.realizable:
        raise UsageError("no policy guarantees this mission (J* = infinity); see 'quadlab synthesize' for the witness")
    C.reset()
    regions, observations = [C.initial_region], []
    queue = _observations(args.observe) if args.observe else None
    region = C.initial_region
    while True:
        if queue is not None:
            if not queue:
                raise UsageError(
                    f"--observe: the observations ran out at {region} before the mission was accepted "
                    f"(visited {' -> '.join(regions)})"
                )
            obs = queue.pop(0)
        else:
            obs = C.worst_observation(region)
        try:
            nxt = C.step(region, obs)
        except ValueError as exc:
            raise UsageError(f"--observe: observation {len(observations) + 1} ({obs!r} at {region}): {exc}") from None
        observations.append(obs)
        if nxt is None:
            break
        regions.append(nxt)
        region = nxt
    if queue:
        raise UsageError(f"--observe: the mission was accepted after {len(observations)} observations; {len(queue)} left over ({','.join(queue)})")
    out = {"regions": regions, "observations": observations, "distance": round(C.distance, 9), "accepted": C.accepted}
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        for k, (r, o) in enumerate(zip(regions, observations)):
            print(f"{k:>3}  at {r:<6} observe {o}")
        print(f"route: {' -> '.join(regions)}   distance {C.distance:.3f} m   accepted: {C.accepted}")
    return 0


# --------------------------------------------------------------------------- simulate / mission


def cmd_simulate(args) -> int:
    from .simulation import MocapConfig, simulate

    s = _synthesize(args)
    if not s.policy.realizable:
        raise UsageError("no policy guarantees this mission (J* = infinity); nothing to fly")
    if args.html:
        _check_writable(args.html)
    observe = _observations(args.observe) if args.observe else None
    gust = None
    if args.gust:
        from .simulation import Gust

        try:
            vals = [float(v) for v in args.gust.split(",")]
        except ValueError:
            raise UsageError(f"--gust: expected START,DURATION,FX,FY, got {args.gust!r}") from None
        if len(vals) != 4:
            raise UsageError(f"--gust: expected START,DURATION,FX,FY, got {args.gust!r}")
        gust = Gust(start=vals[0], duration=vals[1], force=(vals[2], vals[3], 0.0))
    mocap = MocapConfig(noise_std=args.noise, dropout=args.dropout)
    res = simulate(
        s.environment, s.graph, s.control_automaton, observe=observe, adversary=args.adversary,
        random_seed=args.random, controller=args.controller, mocap=mocap, gust=gust,
        cruise_speed=args.speed, record_html=bool(args.html),
    )
    if args.html and res.html:
        from .control_automaton import _write_atomically

        _write_atomically(args.html, res.html)
    out = res.to_dict()
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        for k, v in out.items():
            print(f"{k:>24}: {v}")
        if args.html:
            print(f"meshcat animation written to {args.html}")
    return 0 if res.accepted and not res.failures else 1


def cmd_mission(args) -> int:
    from .case_study import run_case_study

    summary = run_case_study(args.env, args.out, controllers=[c.strip() for c in args.controllers.split(",") if c.strip()])
    failed = [r for r in summary["runs"] if not r["accepted"] or r.get("failures")]
    return 1 if failed else 0


# --------------------------------------------------------------------------- parser


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="quadlab", description="Temporal-logic missions for a quadrotor (Ulusoy et al., ICRA 2013).")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    g = sub.add_parser("graph", help="the environment graph E of an environment file")
    g.add_argument("env")
    g.add_argument("--json", action="store_true", help="print one JSON object")
    g.add_argument("--figure", metavar="PNG", help="write the Fig. 2 picture")
    g.set_defaults(func=cmd_graph)

    a = sub.add_parser("automaton", help="the minimal automaton of an scLTL formula")
    a.add_argument("formula")
    a.add_argument("--props", help="comma-separated propositions (default: the formula's atoms)")
    a.add_argument("--alphabet", choices=["singleton", "powerset"], default="singleton")
    a.add_argument("--acceptance", choices=["informative", "tight"], default="informative")
    a.add_argument("--format", choices=["table", "dot", "hoa", "json"], default="table")
    a.set_defaults(func=cmd_automaton)

    def mission_args(q):
        q.add_argument("env")
        q.add_argument("--formula", help="scLTL mission (default: the file's 'mission')")
        q.add_argument("--acceptance", choices=["informative", "tight"], default="informative")
        q.add_argument("--alphabet", choices=["singleton", "powerset"], default="singleton",
                       help="letters of the automaton (the policy is the same; powerset is larger)")
        q.add_argument("--strict", action="store_true", help="unknown propositions are an error, not a warning")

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

    m = sub.add_parser("simulate", help="fly the mission in the Drake closed loop")
    mission_args(m)
    grp = m.add_mutually_exclusive_group(required=True)
    grp.add_argument("--observe", help="properties shown at each visit, the initial first")
    grp.add_argument("--adversary", action="store_true")
    grp.add_argument("--random", type=int, metavar="SEED")
    m.add_argument("--controller", choices=["pid", "lqr"], default="pid")
    m.add_argument("--speed", type=float, default=0.5, help="cruise speed (m/s)")
    m.add_argument("--noise", type=float, default=0.0005, help="motion-capture noise std (m)")
    m.add_argument("--dropout", type=float, default=0.0, help="motion-capture dropout probability")
    m.add_argument("--gust", metavar="START,DURATION,FX,FY", help="horizontal force pulse (s, s, N, N)")
    m.add_argument("--html", metavar="FILE", help="write the meshcat animation")
    m.add_argument("--json", action="store_true")
    m.set_defaults(func=cmd_simulate)

    ms = sub.add_parser("mission", help="the paper's case study end to end (the main job)")
    ms.add_argument("--env", default=None, help="environment file (default: the bundled surveillance case study)")
    ms.add_argument("--out", default="out", help="folder for figures, animations and exports")
    ms.add_argument("--controllers", default="pid,lqr")
    ms.set_defaults(func=cmd_mission)
    return p


def main(argv=None) -> int:
    from .environment import EnvironmentFileError
    from .scltl import FormulaError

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
