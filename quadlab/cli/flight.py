"""``quadlab simulate``: the Drake closed loop (Sec. IV)."""

from __future__ import annotations

import json

from ._common import UsageError, check_outputs, mission_args, parse_observations, refuse_unrealizable, say, synthesize_from_args


def register(sub) -> None:
    from ..simulation.config import CONTROLLERS

    m = sub.add_parser("simulate", help="fly the mission in the Drake closed loop")
    mission_args(m)
    grp = m.add_mutually_exclusive_group(required=True)
    grp.add_argument("--observe", help="properties shown at each visit, the initial first")
    grp.add_argument("--adversary", action="store_true")
    grp.add_argument("--random", type=int, metavar="SEED")
    m.add_argument("--controller", choices=CONTROLLERS, default=CONTROLLERS[0])
    m.add_argument("--speed", type=float, default=0.5, help="cruise speed (m/s)")
    m.add_argument("--noise", type=float, default=0.0005, help="motion-capture noise std (m)")
    m.add_argument("--dropout", type=float, default=0.0, help="motion-capture dropout probability")
    m.add_argument("--gust", metavar="START,DURATION,FX,FY", help="horizontal force pulse (s, s, N, N)")
    m.add_argument("--html", metavar="FILE", help="write the meshcat animation")
    m.add_argument("--json", action="store_true")
    m.set_defaults(func=cmd_simulate)


def cmd_simulate(args) -> int:
    from ..simulation import MocapConfig, simulate

    check_outputs(html=args.html)
    observe = parse_observations(args.observe) if args.observe is not None else None
    s = synthesize_from_args(args)
    refuse_unrealizable(s, "nothing to fly")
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
        lines = [f"{k:>24}: {v}" for k, v in out.items()]
        if args.html:
            lines.append(f"meshcat animation written to {args.html}")
        say("\n".join(lines))
    return 0 if res.accepted and not res.failures else 1
