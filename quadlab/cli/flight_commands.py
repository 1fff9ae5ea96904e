"""``quadlab simulate``: the Drake closed loop (Sec. IV).  (``quadlab mission``,
the case study, is in ``mission.py``.)"""

from __future__ import annotations

import json

from quadlab.cli import persistent_commands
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
    grp = m.add_mutually_exclusive_group()
    grp.add_argument("--observe", help="properties shown at each visit, the initial first")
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
    try:
        return FlightConfig.from_parameters(
            controller=args.controller, projector=projector, observations=observations, noise=args.noise,
            dropout=args.dropout, latency=args.latency, gust=args.gust, seed=0 if seed is None else seed,
            profile=Profile(cruise_speed=args.speed), max_time=args.max_time, record=bool(args.html),
            fidelity=args.fidelity, sensing=args.sensing, **camera)
    except ValueError as exc:
        raise UsageError(_name_the_option(str(exc))) from None


_OPTIONS = {"mocap.noise_std": "--noise", "mocap.dropout": "--dropout", "mocap.latency": "--latency", "gust": "--gust",
            "seed": "--seed", "max_time": "--max-time", "profile.cruise_speed": "--speed", "fidelity": "--fidelity",
            "sensing": "--sensing", "camera_noise": "--camera-noise", "camera_resolution": "--camera-resolution"}


def _name_the_option(message: str) -> str:
    """``gust: expected ...`` -> ``--gust: expected ...``; ``mocap.dropout must ...`` ->
    ``--dropout: mocap.dropout must ...``."""
    for field, option in _OPTIONS.items():
        if message.startswith(field + ":"):
            return option + message[len(field):]
        if message.startswith(field + " ") or message.startswith(field + "."):
            return f"{option}: {message}"
    return message


def cmd_simulate(args) -> int:
    from quadlab.io.writing import write_text
    from quadlab.simulation import simulate

    config = flight_config_from_args(args)
    check_outputs(html=args.html)
    env = load_environment_from_args(args)
    s = synthesize_from_args(args, env=env)  # with --sensing camera: against what the camera reports
    from quadlab.team_synthesis import refuse_team_flight

    refuse_team_flight(s)  # a team of two or more is not flown yet
    C, limit = s.control_automaton, None
    if persistent_commands.is_persistent(s):
        C = limit = persistent_commands.cycle_limit(s, args.cycles)
    elif args.cycles is not None:
        raise UsageError("--cycles: applies to persistent missions (runs that never end); this mission is co-safe")
    else:
        refuse_unflyable(s)
    # the flight's floor shows the file's properties; the policy reads the camera
    res = simulate(env, s.graph, C, config, meshcat_host=args.meshcat_host)
    if args.html and res.html:
        write_text(args.html, res.html)
    out = res.to_dict()
    if limit is not None:
        out["gaps"] = [round(g, 9) for g in limit.last_run.gaps] if limit.last_run is not None else []
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        lines = [f"{k:>24}: {v}" for k, v in out.items()]
        if args.html:
            lines.append(f"meshcat animation written to {args.html}")
        say("\n".join(lines))
    return 0 if res.accepted and not res.failures else 1
