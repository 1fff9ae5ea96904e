"""The paper's case study end to end (the main job, ``quadlab mission``).

Synthesis on the surveillance environment (Sec. III, Example II.1), exhaustive
verification of the policy, the exports, then Runs 1 and 2 of Sec. V and the
adversarial worst case flown in the Drake closed loop (Sec. IV) with each
controller.  Everything lands in one folder:

=============================  ===============================================
``fig1_environment.png``       the map in the paper's colours (Fig. 1)
``fig2_environment_graph.png`` E with its weights (Fig. 2)
``configuration_space.png``    C(r1, r2) with its visibility graph
``value_iteration.png``        convergence of value iteration vs the exact value
``fig4_trajectories.png``      the flown trajectories over the map (Fig. 4)
``run1.html`` ...              one self-contained meshcat animation per run
``quadlab_policy.m``           the policy as a Matlab function (as in the paper)
``policy.json``, ``policy.py`` the same as JSON and as a Python module
``summary.json``               every figure of the summary table
=============================  ===============================================
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

__all__ = ["DEFAULT_ENVIRONMENT", "PAPER_RUNS", "run_case_study"]

DEFAULT_ENVIRONMENT = Path(__file__).resolve().parent.parent / "data" / "surveillance.yaml"

#: The runs of Sec. V: the properties the projector shows at each visit.
PAPER_RUNS = {
    "run1": {"observe": ["base", "rwd1", "base"], "title": "Run 1 (Fig. 4 top)"},
    "run2": {"observe": ["base", "rwd2", "dmg1", "rwd3", "base"], "title": "Run 2 (Fig. 4 bottom)"},
    "adversary": {"projector": "adversary", "title": "adversarial environment"},
}


def _environment_path(env_path) -> Path:
    if env_path is not None:
        return Path(env_path)
    local = Path("data/surveillance.yaml")
    return local if local.exists() else DEFAULT_ENVIRONMENT


def run_case_study(env_path=None, out_dir="out", controllers=("pid", "lqr"), progress=print,
                   meshcat_host: str = "localhost") -> dict:
    """Run the case study; write figures, animations and exports to ``out_dir``.

    The recordings' meshcat servers listen on ``meshcat_host``.

    Returns the summary (also written to ``summary.json``).
    """
    import matplotlib

    matplotlib.use("Agg")
    from .control_automaton import verify
    from .exports import export_files
    from .environment import load_environment
    from .plotting import plot_configuration_space, plot_environment, plot_environment_graph, plot_runs, plot_value_iteration, save_figure
    from .policy import solve_exact
    from .synthesis import synthesize

    for c in controllers:
        if c not in ("pid", "lqr"):
            raise ValueError(f"unknown controller {c!r}; choose pid or lqr")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    env = load_environment(_environment_path(env_path))

    t0 = time.perf_counter()
    s = synthesize(env)
    t_syn = time.perf_counter() - t0
    exact = solve_exact(s.product)
    check = verify(s.control_automaton)
    sz = s.sizes()
    progress(f"[1/4] synthesis on {env.name} ({env.source}) in {t_syn * 1000:.0f} ms")
    progress(f"      mission: {s.formula}")
    progress(f"      T {sz['ts']['states']} states / {sz['ts']['transitions']} transitions, "
             f"A {sz['fsa']['states']} states, P {sz['product']['states']} states / {sz['product']['transitions']} transitions")
    if not s.policy.realizable:
        progress("      no policy guarantees the mission; the environment's counter-strategy:")
        progress(s.witness().describe())
        raise ValueError(f"{env.source}: the mission is not realizable; nothing to fly")
    progress(f"      worst-case distance J* = {s.policy.worst_case:.3f} m after {s.policy.iterations} value-iteration sweeps "
             f"(exact solver: {exact.worst_case:.3f} m); first action {s.first_action[0]} -> {s.first_action[1]}")
    progress(f"      exhaustive check: {check.runs} behaviours of the environment, all accepted: {check.all_accepted}, "
             f"worst run {check.worst_distance:.3f} m")

    progress("[2/4] figures and exports")
    save_figure(plot_environment(env), out / "fig1_environment.png")
    save_figure(plot_environment_graph(env, s.graph), out / "fig2_environment_graph.png")
    ids = env.region_ids
    save_figure(plot_configuration_space(env, ids[0], ids[1]), out / "configuration_space.png")
    save_figure(plot_value_iteration(s.policy, exact.worst_case), out / "value_iteration.png")
    export_files(s.control_automaton, matlab=out / "quadlab_policy.m", json=out / "policy.json", python=out / "policy.py")

    import logging

    from .simulation import FlightConfig, simulate

    # each recorded run starts its own meshcat server; the animations are saved
    # as files, so the servers' "listening at ..." lines are only noise here
    logging.getLogger("drake").setLevel(logging.WARNING)

    runs = {name: spec for name, spec in PAPER_RUNS.items() if env.name == "surveillance" or name == "adversary"}
    results = []
    trajectories, labels = [], []
    n_total = len(runs) * len(controllers)
    k = 0
    progress(f"[3/4] flying {n_total} missions in the Drake closed loop")
    for name, spec in runs.items():
        for ci, controller in enumerate(controllers):
            k += 1
            record = ci == 0
            config = FlightConfig.from_parameters(controller=controller, projector=spec.get("projector", "observe"),
                                                  observations=spec.get("observe", ()), record=record)
            res = simulate(env, s.graph, s.control_automaton, config, meshcat_host=meshcat_host)
            row = {"run": name, "controller": controller, **res.to_dict(),
                   "events": [[round(float(t), 3), kind, detail] for t, kind, detail in res.events]}
            results.append(row)
            if record and res.html:
                (out / f"{name}.html").write_text(res.html, encoding="utf-8")
                trajectories.append(res.position[:, :2])
                labels.append(f"{spec['title']}: {' -> '.join(res.regions)}")
            status = "ok" if res.accepted and not res.failures else "FAILED: " + "; ".join(res.failures)
            progress(f"      ({k}/{n_total}) {name:<9} {controller:<3} {' -> '.join(res.regions):<26} planned {res.planned_distance:6.3f} m, "
                     f"flown {res.flown_distance:6.3f} m, max error {res.max_tracking_error * 100:4.1f} cm, "
                     f"clearance {res.min_obstacle_clearance:5.3f} m, {res.sim_time:5.1f} s simulated in {res.wall_time:4.2f} s  {status}")
    save_figure(plot_runs(env, trajectories, labels=labels), out / "fig4_trajectories.png")

    summary = {
        "environment": env.name,
        "formula": s.formula,
        "synthesis": s.summary(),
        "synthesis_ms": round(t_syn * 1000, 1),
        "exact_worst_case_distance": exact.worst_case,
        "verification": {"behaviours": check.runs, "all_accepted": check.all_accepted, "worst_distance": check.worst_distance},
        "runs": results,
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=_json_default) + "\n", encoding="utf-8")
    progress("[4/4] summary")
    progress(_table(results))
    progress(f"      outputs in {out}/: " + ", ".join(sorted(p.name for p in out.iterdir())))
    return summary


def _json_default(x):
    if isinstance(x, float) and not math.isfinite(x):
        return None
    raise TypeError(type(x))


def _table(rows) -> str:
    head = f"{'run':<10}{'ctrl':<5}{'route':<28}{'planned':>8}{'flown':>8}{'err cm':>7}{'clear m':>8}{'sim s':>7}{'wall s':>7}{'x RT':>6}  ok"
    lines = [head, "-" * len(head)]
    for r in rows:
        rt = r["sim_time"] / r["wall_time"] if r["wall_time"] else float("nan")
        ok = "yes" if r["accepted"] and not r.get("failures") else "NO"
        lines.append(
            f"{r['run']:<10}{r['controller']:<5}{' -> '.join(r['regions']):<28}{r['planned_distance']:>8.3f}{r['flown_distance']:>8.3f}"
            f"{r['max_tracking_error'] * 100:>7.2f}{r['min_obstacle_clearance']:>8.3f}{r['sim_time']:>7.1f}{r['wall_time']:>7.2f}{rt:>6.0f}  {ok}"
        )
    return "\n".join(lines)
