"""``quadlab mission``: the paper's case study end to end (``quadlab.case_study``),
with its progress and summary table printed here."""

from __future__ import annotations

import math

from quadlab.cli._common import EXIT_FAILED, input_limits, limit_args, parse_choices, reported_warnings, say, size_lines, state_limits


def register(sub) -> None:
    from quadlab.simulation.flight_config import CONTROLLERS

    ms = sub.add_parser("mission", help="the paper's case study end to end (the main job)")
    ms.add_argument("--env", default=None, help="environment file (default: the bundled surveillance case study)")
    ms.add_argument("--out", default="out", help="folder for figures, animations and exports")
    ms.add_argument("--controllers", default=",".join(CONTROLLERS),
                    help=f"comma-separated controllers to fly each run with (default: {','.join(CONTROLLERS)})")
    ms.add_argument("--meshcat-host", default="localhost", help="where the meshcat servers of the recordings listen")
    limit_args(ms)
    ms.set_defaults(func=cmd_mission)


def cmd_mission(args) -> int:
    from quadlab.case_study import check_case_study_folder, compute_case_study, write_case_study
    from quadlab.simulation.flight_config import CONTROLLERS

    controllers = parse_choices("--controllers", args.controllers, CONTROLLERS)
    check_case_study_folder(args.out)
    printer = _Progress()
    with reported_warnings():
        cs = compute_case_study(args.env, controllers, meshcat_host=args.meshcat_host, on_progress=printer,
                                **input_limits(args), **state_limits(args))
    say(f"[3/4] figures, animations and exports into {args.out}")
    written = write_case_study(cs, args.out)
    say("[4/4] summary")
    for name, why in cs.skipped.items():
        say(f"      {name} not flown: {why}")
    if cs.flights:
        say(flight_table(cs.flights))
    say(f"      outputs in {args.out}: " + ", ".join(p.name for p in written))
    return EXIT_FAILED if cs.failed else 0


class _Progress:
    """Prints the case study's progress as ``compute_case_study`` reports it."""

    def __call__(self, cs, flight) -> None:
        if flight is None:
            self.synthesis(cs)
            return
        k, n = len(cs.flights), self.total
        res = flight.result
        status = "ok" if flight.ok else "FAILED: " + "; ".join(res.failures)
        say(f"      ({k}/{n}) {flight.run:<9} {flight.controller:<3} {' -> '.join(res.regions):<26} "
            f"planned {_num(res.planned_distance, 6, 3)} m, flown {_num(res.flown_distance, 6, 3)} m, "
            f"max error {_num(res.max_tracking_error, 4, 1, 100)} cm, "
            f"clearance {_num(res.min_obstacle_clearance, 5, 3)} m, "
            f"{res.sim_time:5.1f} s simulated in {res.wall_time:4.2f} s  {status}")

    def synthesis(self, cs) -> None:
        env, s, check = cs.environment, cs.synthesis, cs.verification
        say(f"[1/4] synthesis on {env.name} ({env.source}) in {cs.synthesis_seconds * 1000:.0f} ms")
        say(f"      mission: {s.formula}")
        say("      " + "; ".join(size_lines(s.sizes())))
        first = "nothing to fly: the mission is accepted at the start" if cs.nothing_to_fly else \
            f"first action {s.first_action[0]} -> {s.first_action[1]}"
        say(f"      worst-case distance J* = {s.minmax_policy.worst_case:.3f} m after {s.minmax_policy.iterations} value-iteration "
            f"sweeps (exact solver: {cs.exact_worst_case:.3f} m); {first}")
        say(f"      exhaustive check: {check.runs} behaviours of the environment, all accepted: {check.all_accepted}, "
            f"worst run {check.worst_distance:.3f} m")
        self.total = len(cs.planned) * len(cs.controllers)
        if self.total:
            say(f"[2/4] flying {self.total} missions in the Drake closed loop")


def _num(x, width, prec, scale=1.0) -> str:
    """A figure that may be missing (None, NaN or infinite: no obstacle, nothing flown)."""
    if x is None or not math.isfinite(x):
        return f"{'-':>{width}}"
    return f"{x * scale:>{width}.{prec}f}"


def flight_table(flights) -> str:
    """The summary table of the flights, one line each."""
    head = f"{'run':<10}{'ctrl':<5}{'route':<28}{'planned':>8}{'flown':>8}{'err cm':>7}{'clear m':>8}{'sim s':>7}{'wall s':>7}{'x RT':>6}  ok"
    lines = [head, "-" * len(head)]
    for f in flights:
        r = f.result
        rt = r.sim_time / r.wall_time if r.wall_time else None
        lines.append(
            f"{f.run:<10}{f.controller:<5}{' -> '.join(r.regions):<28}{_num(r.planned_distance, 8, 3)}"
            f"{_num(r.flown_distance, 8, 3)}{_num(r.max_tracking_error, 7, 2, 100)}{_num(r.min_obstacle_clearance, 8, 3)}"
            f"{r.sim_time:>7.1f}{r.wall_time:>7.2f}{_num(rt, 6, 0)}  {'yes' if f.ok else 'NO'}"
        )
    return "\n".join(lines)
