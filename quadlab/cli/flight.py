"""``quadlab simulate`` and ``mission``: the Drake closed loop (Sec. IV) and the
paper's case study end to end."""

from __future__ import annotations

import json

from ._common import UsageError, check_writable, mission_args, parse_observations, synthesize_from_args


def register(sub) -> None:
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


def cmd_simulate(args) -> int:
    from ..simulation import MocapConfig, simulate

    s = synthesize_from_args(args)
    if not s.policy.realizable:
        raise UsageError("no policy guarantees this mission (J* = infinity); nothing to fly")
    if args.html:
        check_writable(args.html)
    observe = parse_observations(args.observe) if args.observe else None
    gust = None
    if args.gust:
        from ..simulation import Gust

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
        from ..files import write_text

        write_text(args.html, res.html)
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
    from ..case_study import run_case_study

    summary = run_case_study(args.env, args.out, controllers=[c.strip() for c in args.controllers.split(",") if c.strip()])
    failed = [r for r in summary["runs"] if not r["accepted"] or r.get("failures")]
    return 1 if failed else 0
