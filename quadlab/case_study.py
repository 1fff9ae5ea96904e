"""The paper's case study end to end (the main job, ``quadlab mission``).

Synthesis on the surveillance environment (Sec. III, Example II.1), exhaustive
verification of the policy, the exports, then Runs 1 and 2 of Sec. V and the
adversarial worst case flown in the Drake closed loop (Sec. IV) with each
controller.  Three separate steps:

* :func:`compute_case_study` computes everything and returns a
  :class:`CaseStudy` (no files, no prints: what a notebook calls);
* :func:`write_case_study` writes its files into one folder, each atomically
  (:mod:`quadlab.io.writing`); :func:`check_case_study_folder` checks that folder
  before any work;
* the ``quadlab mission`` command (``quadlab.cli.case_study_commands``) prints the progress
  and the summary table.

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
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from quadlab.errors import InputError, UnrealizableError

if TYPE_CHECKING:  # pragma: no cover
    from quadlab.controller.control_automaton import Verification
    from quadlab.environment.definition import Environment
    from quadlab.simulation import SimulationResult
    from quadlab.synthesis import Synthesis

__all__ = [
    "DEFAULT_ENVIRONMENT", "PAPER_RUNS", "CaseStudy", "Flight",
    "check_case_study_folder", "compute_case_study", "write_case_study",
]

DEFAULT_ENVIRONMENT = Path(__file__).resolve().parent.parent / "data" / "surveillance.yaml"

#: The runs of Sec. V: the properties the projector shows at each visit.
PAPER_RUNS: dict[str, dict[str, Any]] = {
    "run1": {"observe": ["base", "rwd1", "base"], "title": "Run 1 (Fig. 4 top)"},
    "run2": {"observe": ["base", "rwd2", "dmg1", "rwd3", "base"], "title": "Run 2 (Fig. 4 bottom)"},
    "adversary": {"projector": "adversary", "title": "adversarial environment"},
}

#: The figures and exports :func:`write_case_study` always writes (besides
#: ``NAME.html`` per recorded run and the figures that need flights or two regions).
FIGURES = ("fig1_environment.png", "fig2_environment_graph.png", "configuration_space.png", "value_iteration.png",
           "fig4_trajectories.png")
EXPORTS = ("quadlab_policy.m", "policy.json", "policy.py")
SUMMARY = "summary.json"



@dataclass
class Flight:
    """One closed-loop flight of the case study."""

    run: str  # a key of PAPER_RUNS
    controller: str
    title: str
    result: SimulationResult

    @property
    def ok(self) -> bool:
        return bool(self.result.accepted and not self.result.failures)

    def row(self) -> dict:
        """The flight's line of ``summary.json``."""
        res = self.result
        return {"run": self.run, "controller": self.controller, **res.to_dict(),
                "events": [[round(float(t), 3), kind, detail] for t, kind, detail in res.events]}


@dataclass
class CaseStudy:
    """Everything the case study computes; :meth:`summary` is ``summary.json``."""

    environment: Environment
    synthesis: Synthesis
    synthesis_seconds: float
    exact_worst_case: float
    verification: Verification
    controllers: tuple[str, ...]
    flights: list[Flight] = field(default_factory=list)
    #: the runs of PAPER_RUNS flown (each with every controller), in order
    planned: list[str] = field(default_factory=list)
    #: the runs of PAPER_RUNS not flown, with the reason
    skipped: dict[str, str] = field(default_factory=dict)

    @property
    def nothing_to_fly(self) -> bool:
        """The mission is accepted in the initial state (e.g. ``true``): J* = 0."""
        return self.synthesis.first_action is None

    @property
    def failed(self) -> list[Flight]:
        return [f for f in self.flights if not f.ok]

    def summary(self) -> dict:
        s, check = self.synthesis, self.verification
        return {
            "environment": self.environment.name,
            "formula": s.formula,
            "synthesis": s.summary(),
            "synthesis_ms": round(self.synthesis_seconds * 1000, 1),
            "exact_worst_case_distance": self.exact_worst_case,
            "verification": {"behaviours": check.runs, "all_accepted": check.all_accepted,
                             "worst_distance": check.worst_distance},
            "runs": [f.row() for f in self.flights],
            "skipped_runs": dict(self.skipped),
        }


def _environment_path(env_path) -> Path:
    if env_path is not None:
        return Path(env_path)
    local = Path("data/surveillance.yaml")
    return local if local.exists() else DEFAULT_ENVIRONMENT


def _check_controllers(controllers) -> tuple[str, ...]:
    from quadlab.simulation.flight_config import CONTROLLERS

    if controllers is None:
        return tuple(CONTROLLERS)
    if isinstance(controllers, str) or not controllers:
        raise InputError(f"controllers: expected a non-empty list of {', '.join(CONTROLLERS)}, got {controllers!r}")
    for c in controllers:
        if c not in CONTROLLERS:
            raise InputError(f"controllers: unknown controller {c!r}; choose from {', '.join(CONTROLLERS)}")
    return tuple(controllers)


def compute_case_study(env=None, controllers=None, *, record=True, max_bytes=None, max_states=None,
                       meshcat_host: str = "localhost", on_progress=None) -> CaseStudy:
    """Synthesise, verify and fly the case study; no files, no output.

    Parameters
    ----------
    env : Environment, path, or None for the bundled surveillance case study.
    controllers : the controllers to fly each run with (default: every one of
        ``quadlab.simulation.CONTROLLERS``).
    record : keep a meshcat animation of each run (with the first controller).
    max_bytes, max_states : the limits of ``load_environment`` and of the
        automaton (their defaults when None).
    meshcat_host : where the recordings' meshcat servers listen.
    on_progress : called as ``on_progress(case_study, flight)``: once with
        ``flight=None`` after synthesis and verification, then after each flight.

    Raises
    ------
    UnrealizableError
        No policy guarantees the mission; ``details`` is the counter-strategy.

    Examples
    --------
    >>> cs = compute_case_study(controllers=["pid"])  # doctest: +SKIP
    >>> round(cs.synthesis.policy.worst_case, 3), [f.result.regions for f in cs.flights][0]  # doctest: +SKIP
    (9.631, ['r5', 'r1', 'r5'])
    """
    from quadlab.controller.control_automaton import verify
    from quadlab.environment.definition import Environment, load_environment
    from quadlab.objectives.minmax import solve_exact
    from quadlab.synthesis import synthesize

    controllers = _check_controllers(controllers)
    if not isinstance(env, Environment):
        env = load_environment(_environment_path(env), **({} if max_bytes is None else {"max_bytes": max_bytes}))
    t0 = time.perf_counter()
    s = synthesize(env, **({} if max_states is None else {"max_states": max_states}))
    t_syn = time.perf_counter() - t0
    UnrealizableError.check(s, "nothing to export or fly")
    cs = CaseStudy(env, s, t_syn, solve_exact(s.product).worst_case, verify(s.control_automaton), controllers)
    if cs.nothing_to_fly:
        cs.skipped = {name: "the mission is accepted at the start" for name in PAPER_RUNS}
        if on_progress is not None:
            on_progress(cs, None)
        return cs

    import logging

    from quadlab.simulation import FlightConfig, dry_run, simulate

    for name, spec in PAPER_RUNS.items():
        if "observe" in spec:
            if env.name != "surveillance":
                cs.skipped[name] = f"a run of the paper's surveillance map, not of {env.name}"
                continue
            try:
                dry_run(env, s.graph, s.control_automaton, spec["observe"])
            except InputError as exc:
                cs.skipped[name] = f"its observations do not fit this mission: {exc}"
                continue
        cs.planned.append(name)
    if on_progress is not None:
        on_progress(cs, None)
    # each recorded run starts its own meshcat server; the animations are kept
    # in memory, so the servers' "listening at ..." lines are only noise here
    logging.getLogger("drake").setLevel(logging.WARNING)
    for name in cs.planned:
        spec = PAPER_RUNS[name]
        for ci, controller in enumerate(controllers):
            config = FlightConfig.from_parameters(controller=controller, projector=spec.get("projector", "observe"),
                                                  observations=spec.get("observe", ()), record=record and ci == 0)
            res = simulate(env, s.graph, s.control_automaton, config, meshcat_host=meshcat_host)
            cs.flights.append(Flight(name, controller, spec["title"], res))
            if on_progress is not None:
                on_progress(cs, cs.flights[-1])
    return cs


def check_case_study_folder(out_dir) -> Path:
    """Check, before any work, that ``out_dir`` is (or can be made) a writable
    folder and that none of the case study's file names in it is taken by a
    folder.

    Raises :class:`quadlab.io.writing.OutputError` naming the path.
    """
    from quadlab.io.writing import check_output_folder, check_output_path

    out = check_output_folder(out_dir)
    if out.exists():
        for name in (*FIGURES, *EXPORTS, SUMMARY, *(f"{run}.html" for run in PAPER_RUNS)):
            check_output_path(out / name)
    return out


def write_case_study(cs: CaseStudy, out_dir) -> list[Path]:
    """Write the case study's figures, animations, exports and ``summary.json``
    into ``out_dir`` (created if needed), each file atomically.

    Returns the paths written, in order.
    """
    import matplotlib

    matplotlib.use("Agg")
    from quadlab.controller.exports import export_files
    from quadlab.io.writing import OutputError, write_text
    from quadlab.viz.meshcat_page import annotated_page, flight_caption
    from quadlab.viz.notebook import playable_page
    from quadlab.viz.plotting import (
        plot_configuration_space,
        plot_environment,
        plot_environment_graph,
        plot_runs,
        plot_value_iteration,
        save_figure,
    )

    out = check_case_study_folder(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"{out}: cannot create the folder: {exc.strerror or exc}") from None
    env, s = cs.environment, cs.synthesis
    written = []

    def figure(name, ax):
        save_figure(ax, out / name)
        written.append(out / name)

    figure("fig1_environment.png", plot_environment(env))
    figure("fig2_environment_graph.png", plot_environment_graph(env, s.graph))
    ids = env.region_ids
    if len(ids) >= 2:
        figure("configuration_space.png", plot_configuration_space(env, ids[0], ids[1]))
    figure("value_iteration.png", plot_value_iteration(s.minmax_policy, cs.exact_worst_case))
    written += export_files(s.control_automaton, **{kind: out / name for kind, name in zip(("matlab", "json", "python"), EXPORTS)})
    trajectories, labels, visits = [], [], []
    for f in cs.flights:
        if f.result.html:
            # the page plays once when opened, with a visible pause/replay button
            page = annotated_page(f.result.html, env, flight_caption(f.title, f.controller, f.result))
            written.append(write_text(out / f"{f.run}.html", playable_page(page)))
            trajectories.append(f.result.position[:, :2])
            labels.append(f"{f.title}, flown by {f.controller}\nobserved {' '.join(f.result.observations)}")
            visits.append(f.result.regions)
    if trajectories:
        figure("fig4_trajectories.png", plot_runs(env, trajectories, labels=labels, visits=visits))
    written.append(write_text(out / SUMMARY, json.dumps(cs.summary(), indent=2) + "\n"))
    return written
