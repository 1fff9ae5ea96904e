"""``quadlab simulate``: the Drake closed loop (Sec. IV).  (``quadlab mission``,
the case study, is in ``mission.py``.)"""

from __future__ import annotations

import dataclasses
import json

from quadlab.cli import persistent_commands
from quadlab.cli.team_commands import is_team, one_vehicle_rounds, parse_rounds, refuse_unguaranteed, team_args
from quadlab.errors import InputError
from quadlab.objectives import PERSISTENT
from quadlab.simulation.flight_config import ProjectorConfig
from quadlab.cli._common import (
    UsageError,
    check_outputs,
    load_environment_from_args,
    mission_args,
    objective_args,
    parse_observations,
    positive_int,
    refuse_unflyable,
    say,
    synthesize_from_args,
)


#: What ``--random`` and ``--sample`` hold when given without a seed: not an
#: int, so that no number given on the command line (-1 included) can mean it.
_NO_SEED = object()


def register(sub) -> None:
    from quadlab.simulation.flight_config import CONTROLLERS, FIDELITIES, SENSING

    m = sub.add_parser("simulate", help="fly the mission in the Drake closed loop")
    mission_args(m)
    objective_args(m)
    team_args(m)
    grp = m.add_mutually_exclusive_group()
    grp.add_argument("--observe", help="properties shown at each visit, the initial first; for a team, rounds "
                                       "VEHICLE=PROPERTY,.../... (the first: every vehicle's initial region)")
    grp.add_argument("--adversary", action="store_true", help="the policy's worst case at every visit (the default)")
    grp.add_argument("--random", type=int, nargs="?", const=_NO_SEED, metavar="SEED",
                     help="uniformly random properties (SEED: the same as --seed)")
    grp.add_argument("--sample", type=int, nargs="?", const=_NO_SEED, metavar="SEED",
                     help="probabilistic regions draw from their probabilities, the others are adversarial "
                          "(SEED: the same as --seed)")
    m.add_argument("--seed", type=int, default=None,
                   help="seed of everything random in the flight: projector draws and sensor noise (default 0)")
    m.add_argument("--controller", choices=CONTROLLERS, default=CONTROLLERS[0])
    m.add_argument("--fidelity", choices=FIDELITIES, default=FIDELITIES[0],
                   help="exact: the faithful loop (faults, time-varying filter); fast: Drake's C++ systems, "
                        "no dropout or latency (default exact)")
    m.add_argument("--sensing", choices=SENSING, default=SENSING[0],
                   help="projector: read what the projector shows; camera: an onboard camera's frame "
                        "(default projector)")
    m.add_argument("--camera-noise", type=float, default=None,
                   help="camera pixel noise std, on colours in [0, 1] (with --sensing camera; default 0)")
    m.add_argument("--camera-resolution", type=int, default=None,
                   help="camera image side in pixels (with --sensing camera; default 64)")
    m.add_argument("--speed", type=float, default=0.5, help="cruise speed (m/s)")
    m.add_argument("--noise", type=float, default=0.0005, help="motion-capture noise std (m)")
    m.add_argument("--dropout", type=float, default=0.0, help="motion-capture dropout probability")
    m.add_argument("--latency", type=float, default=0.0, help="motion-capture latency (s)")
    m.add_argument("--gust", metavar="START,DURATION,FX,FY", help="horizontal force pulse (s, s, N, N)")
    m.add_argument("--max-time", type=float, default=300.0, help="simulated time limit (s)")
    m.add_argument("--html", metavar="FILE", help="write the meshcat animation")
    m.add_argument("--meshcat-host", default="localhost",
                   help="where the meshcat server listens (default localhost; 0.0.0.0 for every interface)")
    m.add_argument("--cycles", type=positive_int, metavar="N",
                   help="persistent missions: fly until the optimising proposition has been shown N times after the start")
    m.add_argument("--json", action="store_true")
    m.set_defaults(func=cmd_simulate)


def flight_config_from_args(args):
    """The :class:`~quadlab.simulation.FlightConfig` of ``quadlab simulate``'s options."""
    from quadlab.simulation import FlightConfig, Profile

    seed = args.seed
    for option in ("random", "sample"):
        given = getattr(args, option)
        if given is not None and given is not _NO_SEED:
            if given < 0:
                raise UsageError(f"--{option}: the seed must be a whole number >= 0, got {given}")
            if seed is not None and seed != given:
                raise UsageError(f"--{option} {given} and --seed {seed}: give the seed once")
            seed = given
    if args.observe is not None:
        projector, observations = "observe", parse_observations(args.observe)
    elif args.random is not None:
        projector, observations = "random", ()
    elif args.sample is not None:
        projector, observations = "sample", ()
    else:
        projector, observations = "adversary", ()
    camera = {k: v for k, v in (("camera_noise", args.camera_noise), ("camera_resolution", args.camera_resolution))
              if v is not None}
    # a bad value is a FlightConfigError naming its field, which the command shows as the option (OPTIONS)
    return FlightConfig.from_parameters(
        controller=args.controller, projector=projector, observations=observations, noise=args.noise,
        dropout=args.dropout, latency=args.latency, gust=args.gust, seed=0 if seed is None else seed,
        profile=Profile(cruise_speed=args.speed), max_time=args.max_time, record=bool(args.html),
        fidelity=args.fidelity, sensing=args.sensing, **camera)


def team_flight_config(s, args, config, limit=None):
    """A team's flight: its options checked and ``--observe``'s rounds (``q1=base,q2=rwd3/q1=rwd2/...``)
    turned into the projector's visit order (round after round, the arriving vehicles in team order).
    ``limit``: a persistent team's flight of N cycles (its rounds are checked against it)."""
    from quadlab.simulation.team_loop import check_team_config

    if limit is None:
        refuse_unguaranteed(s, "nothing to fly")
        refuse_unflyable(s)
    check_team_config(config)
    if args.observe is None:
        return config
    if "=" not in args.observe:
        raise UsageError(f"--observe: a team of {len(s.team)} reads rounds VEHICLE=PROPERTY,.../..., got {args.observe!r}")
    rounds = parse_rounds(args.observe)
    C = s.control_automaton if limit is None else limit.team
    try:
        if limit is not None:  # the cycles' own checks: ran out, left over
            limit.run(rounds)
            return _visits(config, C, rounds)
        run = C.run(rounds)
    except InputError as exc:
        raise UsageError(f"--observe: {exc}") from None
    if len(run.rounds) < len(rounds):
        raise UsageError(f"--observe: the mission is accepted after round {len(run.rounds)}; "
                         f"{len(rounds) - len(run.rounds)} more given")
    if not run.accepted:
        raise UsageError(f"--observe: the {len(rounds)} rounds run out before the mission is accepted")
    return _visits(config, C, rounds)


def _visits(config, C, rounds):
    """``config`` with the projector showing ``rounds`` in visit order (the arriving vehicles in team order)."""
    visits = tuple(rnd[v] for rnd in rounds for v in C.vehicles if v in rnd)
    return dataclasses.replace(config, projector=ProjectorConfig("observe", visits))


def _team_page(env, res) -> str:
    """A team's meshcat page with its legend (each vehicle in its colour) and caption."""
    from quadlab.viz.meshcat_page import annotated_page, team_caption

    return annotated_page(res.html, env, team_caption("Team flight", res.controller, res), vehicles=list(res.vehicles))


def _vehicle_line(f: dict) -> str:
    def metres(x):
        return "n/a" if x is None else f"{x:.3f} m"

    return (f"{' -> '.join(f['regions'])} (observed {', '.join(f['observations'])}); planned {metres(f['planned_distance'])}, "
            f"flown {metres(f['flown_distance'])}, max tracking error {metres(f['max_tracking_error'])}")


def cmd_simulate(args) -> int:
    from quadlab.io.writing import write_text
    from quadlab.simulation import simulate

    config = flight_config_from_args(args)
    check_outputs(html=args.html)
    env = load_environment_from_args(args)
    s = synthesize_from_args(args, env=env)  # with --sensing camera: against what the camera reports
    C, limit = s.control_automaton, None
    if s.mission_class == PERSISTENT:
        C = limit = persistent_commands.cycle_limit(s, args.cycles)
    elif args.cycles is not None:
        raise UsageError("--cycles: applies to persistent missions (runs that never end); this mission is co-safe")
    elif not is_team(s):
        refuse_unflyable(s)
    team = is_team(s) or (limit is not None and limit.team is not None)
    if team:  # two or more vehicles in one diagram
        config = team_flight_config(s, args, config, limit)
    if not team and args.observe is not None and "=" in args.observe:  # a team of one's rounds
        config = dataclasses.replace(config, projector=ProjectorConfig("observe", tuple(one_vehicle_rounds(args.observe, s))))
    # the flight's floor shows the file's properties; the policy reads the camera
    res = simulate(env, s.graph, C, config, meshcat_host=args.meshcat_host)
    if args.html and res.html:
        write_text(args.html, _team_page(env, res) if team else res.html)
    out = res.to_dict()
    if limit is not None:
        out["gaps"] = [round(g, 9) for g in limit.last_run.gaps] if limit.last_run is not None else []
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        lines = [f"{k:>24}: {v}" for k, v in out.items() if k != "vehicles"]
        lines += [f"{v:>24}: {_vehicle_line(f)}" for v, f in out.get("vehicles", {}).items()]
        if args.html:
            lines.append(f"meshcat animation written to {args.html}")
        say("\n".join(lines))
    return 0 if res.accepted and not res.failures else 1
