"""Running a campaign on Dask: :func:`run_campaign`.

The driver (this process) expands the campaign file, loads every environment
(a bad one is an error before anything runs), and submits to a Dask cluster
one synthesis task per distinct (environment, mission, objective, budget,
sensing, team) and one flight task per row, each flight depending on its synthesis, so the
synthesis travels to the workers with the tasks (workers need quadlab
installed, nothing else).  As flights finish, their rows go into the Parquet
dataset in batches (:mod:`quadlab.campaign.dataset`).

* With no cluster given, a :class:`distributed.LocalCluster` of ``workers``
  processes (default: the number of cores) on 127.0.0.1, dashboard off.
* With ``scheduler="tcp://HOST:8786"``, an existing cluster.
* A worker that dies mid-flight has its task rescheduled elsewhere by the
  scheduler; the dataset keeps each flight once, by its ``flight`` number.
* Ctrl-C (KeyboardInterrupt) saves every finished row, then raises
  :class:`CampaignInterrupted`; ``resume=True`` flies only the missing rows.
* The rows are streamed: a window of flights (:data:`WINDOW_PER_WORKER` per
  worker) is submitted ahead of the finished ones, so a large campaign never
  sits in the driver's memory.
* Everything is checked before anything is written: the parameters, the
  folder and its parts (:mod:`quadlab.campaign.folder`), the scheduler's
  address (:mod:`quadlab.campaign.cluster`, probed before Dask connects).  One
  run at a time holds the folder's lock.
"""

from __future__ import annotations

import contextlib
import itertools
import json
import math
import os
import socket
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from quadlab.campaign import folder
from quadlab.campaign.axes import check_cycles, check_teams
from quadlab.campaign.cluster import check_where, connect, local_cluster
from quadlab.campaign.dataset import DatasetWriter, error_row, finished_flights
from quadlab.campaign.rows import flight_columns
from quadlab.errors import CampaignError
from quadlab.campaign.spec import CampaignSpec, CampaignSpecError, load_spec
from quadlab.io.writing import write_text

__all__ = ["CampaignError", "CampaignInterrupted", "CampaignResult", "Progress", "fly", "local_cluster", "prepare",
           "run_campaign", "synthesize_once"]


class CampaignInterrupted(Exception):
    """Ctrl-C: the finished rows are saved; ``result`` says how many."""

    def __init__(self, result: CampaignResult):
        super().__init__(f"interrupted after {result.done} of {result.total} flights; finished rows are saved")
        self.result = result


@dataclass
class CampaignResult:
    """What a campaign run did.

    ``total`` flights in the expansion (after ``limit``), ``skipped`` already in
    the dataset, ``done`` flown now (``failed`` and ``errors`` among them);
    ``wall`` is the time from the first submission to the last row (cluster
    start-up excluded), ``first_result`` the time to the first row,
    ``simulate_seconds`` the sum of the flights' ``simulate`` calls,
    ``syntheses`` the number of synthesis tasks submitted.
    """

    out: Path
    total: int
    skipped: int = 0
    done: int = 0
    failed: int = 0
    errors: int = 0
    wall: float = 0.0
    first_result: float = math.nan
    simulate_seconds: float = 0.0
    workers: int = 0
    syntheses: int = 0
    times: list = field(default_factory=list, repr=False)

    @property
    def rate(self) -> float:
        """Flights per second of wall time."""
        return self.done / self.wall if self.wall > 0 else math.nan


# --------------------------------------------------------------------------- the tasks (run on the workers)


@dataclass
class _Synthesis:
    """A synthesis as it travels to the flights: the objects, or why there are none.

    ``worst_case`` is J* (m) of a co-safe mission, ``worst_case_gap`` the
    guaranteed gap (m) of a persistent one (None where there is none)."""

    environment: object = None
    graph: object = None
    control_automaton: object = None
    worst_case: float | None = None
    error: str | None = None
    worst_case_gap: float | None = None
    persistent: bool = False
    makespan: bool = False  # a team's makespan cost: ``worst_case`` is J* in metres of makespan

    def figures(self) -> dict:
        """The synthesis' columns of a row: ``worst_case_distance``, and ``worst_case_gap``
        on a persistent mission, ``worst_case_makespan`` (instead of the distance) on a
        team's makespan cost."""
        if self.makespan:
            return {"worst_case_distance": None, "worst_case_makespan": self.worst_case}
        out = {"worst_case_distance": self.worst_case}
        if self.persistent:
            out["worst_case_gap"] = self.worst_case_gap
        return out


def _finite(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def synthesize_once(env, formula: str, objective: str, budget: float | None,
                    sensing: str = "projector", team: str | None = None) -> _Synthesis:
    """The synthesis shared by every flight of one (environment, mission, objective, budget, sensing, team)."""
    from quadlab.synthesis import synthesize

    try:
        kw: dict = {"sensing": sensing} if sensing != "projector" else {}
        if team is not None:
            kw["team"] = team
        s = synthesize(env, formula, objective=objective, budget=budget, **kw)
    except Exception as exc:  # a row's error, not a crash of the campaign
        return _Synthesis(error=_one_line(exc))
    return _flyable(env, s, team is not None)


def _flyable(env, s, team: bool) -> _Synthesis:
    """What the flights of the synthesis ``s`` take, or why they cannot fly."""
    from quadlab.objectives import PERSISTENT

    if s.mission_class == PERSISTENT:  # flown for the rows' cycles (:func:`fly`)
        gap = _finite(s.worst_case_gap)
        if s.control_automaton is None:
            return _Synthesis(error=f"no policy guarantees the mission {s.formula!r} (worst-case gap = infinity); "
                                    "nothing to fly", persistent=True)
        return _Synthesis(env, s.graph, s.control_automaton, None, worst_case_gap=gap, persistent=True)
    wc = _finite(float(s.minmax_policy.worst_case))
    makespan = team and "worst_case_makespan" in s.summary()  # the cost the team's J* is in
    refusal = s.flight_refusal()  # the rule of ``quadlab simulate`` too
    if refusal is not None:
        return _Synthesis(worst_case=None, error=refusal, makespan=makespan)
    # the flights' floor shows the file's properties (with the camera, the policy reads what it reports)
    return _Synthesis(env, s.graph, s.control_automaton, wc, makespan=makespan)


def fly(synthesis: _Synthesis, params: dict, timeout_s: float | None) -> tuple[dict, float]:
    """Fly one row; returns ``(row, seconds of the simulate call)``.  Never raises:
    a failure is a row with status ``failed``, an exception one with ``error``.
    A row with ``cycles`` flies the persistent policy until its optimising
    proposition has been shown that many times (``quadlab simulate --cycles``)
    and carries the flown ``gaps``."""
    worker = _worker_name()
    if synthesis.error is not None:
        return _error_row(params, synthesis.error, worker, synthesis), 0.0
    from quadlab.simulation import FlightConfig, simulate

    t0 = time.perf_counter()
    try:
        names = (*FlightConfig.PARAMETERS, *(k for k in FlightConfig.OPTIONAL_PARAMETERS if k in params))
        config = FlightConfig.from_parameters(**{k: params[k] for k in names})
        C = limit = _cycle_limit(synthesis, params.get("cycles"))
        result = simulate(synthesis.environment, synthesis.graph, C or synthesis.control_automaton, config,
                          wall_timeout=timeout_s)
        columns = flight_columns(result, team="team" in params)
    except Exception as exc:
        return _error_row(params, _one_line(exc), worker, synthesis), time.perf_counter() - t0
    seconds = time.perf_counter() - t0
    row = dict(params)
    row.update(columns)
    if limit is not None:  # as ``simulate --cycles --json`` gives them
        row["gaps"] = [round(g, 9) for g in limit.last_run.gaps] if limit.last_run is not None else []
    row.update(**synthesis.figures(), status="success" if result.success else "failed", error=None, worker=worker)
    return row, seconds


def _error_row(params: dict, message: str, worker: str, synthesis: _Synthesis) -> dict:
    figures = synthesis.figures()
    return error_row(params, message, worker, figures.pop("worst_case_distance"), **figures)


def _cycle_limit(synthesis: _Synthesis, cycles: int | None):
    """The persistent policy as a flight of ``cycles`` cycles (None for a co-safe mission)."""
    if not synthesis.persistent:
        return None
    from quadlab.controller.persistent_control import CycleLimit

    if cycles is None:  # prepare() refuses a persistent mission without the axis; a row given directly
        raise CampaignError("cycles: the mission is persistent, so a flight never ends: give the row its cycles")
    return CycleLimit(synthesis.control_automaton, int(cycles))


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0] if text else ''}"[:500]


def _worker_name() -> str:
    try:
        from distributed import get_worker

        return str(get_worker().address)
    except (ImportError, ValueError):
        return f"{socket.gethostname()}:{os.getpid()}"


# --------------------------------------------------------------------------- preparing


@dataclass
class _Prepared:
    spec: CampaignSpec
    environments: dict  # name -> Environment
    texts: dict  # name -> YAML text (generated: written to DIR/environments)
    paths: dict  # name -> path in the rows
    missions: dict  # name -> the file's mission
    digest: str

    def iter_rows(self, limit: int | None = None):
        """The rows in the expansion order (the first ``limit``), one at a time."""
        rows = self.spec.iter_flights(self.paths, self.missions)
        return rows if limit is None else itertools.islice(rows, limit)

    @property
    def rows(self) -> list:
        """Every row (a list: for small campaigns and tests)."""
        return list(self.iter_rows())


def prepare(spec: CampaignSpec, out: Path) -> _Prepared:
    """Load every environment and resolve every mission: all spec errors surface here."""
    import yaml

    from quadlab.environment.definition import environment_from_dict, load_environment
    from quadlab.io.reading import read_text

    envs, texts, paths, missions = {}, {}, {}, {}
    for axis in spec.environments:
        if axis.path is not None:
            env = load_environment(axis.path)
            texts[axis.name] = read_text(axis.path)
            paths[axis.name] = axis.path
        else:
            try:
                data = axis.environment_dict()
            except ValueError as exc:
                raise CampaignSpecError(f"{spec.source}: environments ({axis.name}): {exc}") from None
            texts[axis.name] = yaml.safe_dump(data, sort_keys=False)
            path = out / "environments" / f"{axis.name}.yaml"
            env = environment_from_dict(data, source=str(path))
            paths[axis.name] = str(path)
        envs[axis.name] = env
        if env.mission is not None:
            missions[axis.name] = env.mission
        elif "file" in spec.missions:
            where = f"missions[{spec.missions.index('file')}]"
            raise CampaignSpecError(f"{spec.source}: {where}: 'file', but environment {axis.name} has no mission; "
                                    "give the missions as formulas")
    check_teams(spec, envs)
    check_cycles(spec, missions)
    return _Prepared(spec, envs, texts, paths, missions, spec.digest(texts))


def _env_name_of(prepared: _Prepared) -> dict:
    return {path: name for name, path in prepared.paths.items()}


# --------------------------------------------------------------------------- progress


class Progress:
    """Flights done, failures so far, rate and time left: a bar on a terminal
    (stderr), a live line under Jupyter, a line now and then otherwise."""

    def __init__(self, total: int, enabled: bool = True, stream=None):
        self.total, self.enabled = total, enabled
        self.stream = stream or sys.stderr
        self.t0 = time.perf_counter()
        self._last = 0.0
        self._handle = None
        self._jupyter = enabled and _in_jupyter()
        self._tty = enabled and hasattr(self.stream, "isatty") and self.stream.isatty()

    def line(self, done: int, failed: int) -> str:
        elapsed = time.perf_counter() - self.t0
        rate = done / elapsed if elapsed > 0 else 0.0
        left = (self.total - done) / rate if rate > 0 else math.inf
        frac = done / self.total if self.total else 1.0
        bar = "#" * int(30 * frac) + "-" * (30 - int(30 * frac))
        eta = f"{left:5.0f} s left" if math.isfinite(left) else "   ? s left"
        return f"[{bar}] {done}/{self.total} flights, {failed} not successful, {rate:5.2f}/s, {eta}"

    def update(self, done: int, failed: int, final: bool = False) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if not final and now - self._last < (0.2 if (self._tty or self._jupyter) else 10.0):
            return
        self._last = now
        text = self.line(done, failed)
        if self._jupyter:
            from IPython.display import display

            if self._handle is None:
                self._handle = display({"text/plain": text}, raw=True, display_id=True)
            else:
                self._handle.update({"text/plain": text}, raw=True)
        elif self._tty:
            self.stream.write("\r" + text + ("\n" if final else ""))
            self.stream.flush()
        else:
            print(text, file=self.stream, flush=True)


def _in_jupyter() -> bool:
    ipython = sys.modules.get("IPython")
    if ipython is None:
        return False
    shell = ipython.get_ipython() if hasattr(ipython, "get_ipython") else None
    return shell is not None and hasattr(shell, "kernel")


# --------------------------------------------------------------------------- running


def _check_out(out: Path, resume: bool, digest: str) -> None:
    folder.check_out(out)
    if not resume:
        if out.exists() and any(p.name != folder.LOCK_NAME for p in out.iterdir()):
            raise CampaignError.worded("{path}: the output folder is not empty; give {resume} to continue the "
                                       "campaign there, or another folder", path=out)
        return
    if not (out / "campaign.json").exists():
        raise CampaignError(f"{out}: no campaign to resume there (no campaign.json)")
    old = folder.read_metadata(out)["digest"]
    if old != digest:
        raise CampaignError.worded("{path}: the campaign file or its environments changed since the campaign "
                                   "started (digest {old} there, {new} now); {resume} refuses it",
                                   path=out, old=old[:12], new=digest[:12])


def _write_metadata(out: Path, prepared: _Prepared, spec_text: str | None) -> None:
    for axis in prepared.spec.environments:
        if axis.generate is not None:
            folder.make_part(out / "environments")
            write_text(prepared.paths[axis.name], prepared.texts[axis.name])
    if spec_text is not None:
        write_text(out / "spec.yaml", spec_text)
    meta = {"name": prepared.spec.name, "digest": prepared.digest, "flights": prepared.spec.count(),
            "source": prepared.spec.source}
    write_text(out / "campaign.json", json.dumps(meta, indent=2) + "\n")


def run_campaign(spec: CampaignSpec | str | Path, out: str | Path, *, workers: int | None = None,
                 scheduler: str | None = None, client=None, resume: bool = False, limit: int | None = None,
                 progress: bool = True, batch_size: int | None = None, flush_seconds: float = 5.0,
                 on_row=None, announce=None) -> CampaignResult:
    """Run (or resume) a campaign; returns a :class:`CampaignResult`.

    Parameters
    ----------
    spec : CampaignSpec or path of the campaign file
    out : the output folder (``flights.parquet``, ``environments/``, ``spec.yaml``, ``campaign.json``)
    workers : size of the LocalCluster started when no ``scheduler`` nor ``client`` is given
    scheduler : address of an existing Dask scheduler (``tcp://HOST:8786``)
    client : an existing ``distributed.Client`` (e.g. a notebook's)
    resume : continue in a non-empty ``out``, flying only the rows not yet there
    limit : fly only the first ``limit`` rows of the expansion
    progress : show the progress bar
    batch_size : rows per part file (default: about a twentieth of the campaign, 1 to 100)
    flush_seconds : write a part file at least this often while flights finish
    on_row : called with each finished row (tests, notebooks)
    announce : called with the :class:`CampaignResult` (``total``, ``skipped``) before anything runs

    Raises
    ------
    CampaignSpecError, CampaignError
        Before anything runs.
    CampaignInterrupted
        On Ctrl-C, after saving every finished row.
    """
    out = Path(out)
    spec, spec_text = _checked_arguments(spec, limit, workers, scheduler, client)
    prepared = prepare(spec, out)
    result = _planned(prepared, out, resume, limit)
    if announce is not None:
        announce(result)
    if resume and result.total == result.skipped:
        return result  # nothing to fly, nothing to write
    with _opened(out, prepared, spec_text, result, workers, scheduler, client) as (client, writer):
        if client is not None and result.skipped < result.total:
            _fly_all(client, prepared, writer, result, limit, progress=progress, batch_size=batch_size,
                     flush_seconds=flush_seconds, on_row=on_row)
    return result


def _checked_arguments(spec, limit, workers, scheduler, client) -> tuple[CampaignSpec, str | None]:
    """Phase 1, the arguments: ``limit`` and the cluster's (:func:`check_where`) checked, and
    the campaign file read (its spec and its text, written to ``spec.yaml``; None for a
    :class:`CampaignSpec` given as a value)."""
    if limit is not None and (isinstance(limit, bool) or not isinstance(limit, int) or limit < 0):
        raise CampaignError.worded("{limit} must be a whole number >= 0, got {got}", got=repr(limit))
    check_where(workers, scheduler, client)
    if isinstance(spec, CampaignSpec):
        return spec, None
    from quadlab.io.reading import read_text

    spec = load_spec(spec)
    return spec, read_text(spec.source)


def _planned(prepared: _Prepared, out: Path, resume: bool, limit: int | None) -> CampaignResult:
    """Phase 2 (after :func:`prepare`), the plan: the output folder checked against ``resume``
    and the campaign's digest (:func:`_check_out`), and the result started with the flights
    to make (``total``) and those a resumed dataset already has (``skipped``)."""
    _check_out(out, resume, prepared.digest)
    count = prepared.spec.count()
    total = count if limit is None else min(limit, count)
    done_before = {f for f in finished_flights(out / "flights.parquet") if f < total} if resume else set()
    return CampaignResult(out=out, total=total, skipped=len(done_before))


@contextlib.contextmanager
def _opened(out: Path, prepared: _Prepared, spec_text: str | None, result: CampaignResult, workers, scheduler,
            client):
    """Phase 3, the folder and the cluster: yields ``(client, writer)``, the client None when
    there is nothing to fly, with the folder locked and its metadata written.  The lock and
    a cluster started here are released on leaving.

    An existing folder is locked first (a second run is refused before it connects); a new
    one is made only once connected, so a dead scheduler leaves nothing behind.
    ``result.skipped`` is counted again under the lock: what the dataset holds now."""
    with contextlib.ExitStack() as stack:
        if out.exists():
            stack.enter_context(folder.FolderLock(out))
        if result.total > result.skipped:
            client, cluster, owned = connect(workers, scheduler, client)
            if owned:
                stack.callback(_close, client, cluster)
        else:
            client = None
        if not out.exists():
            out.mkdir(parents=True, exist_ok=True)
            stack.enter_context(folder.FolderLock(out))
        _write_metadata(out, prepared, spec_text)
        writer = DatasetWriter(folder.make_part(out / "flights.parquet"))
        result.skipped = sum(1 for f in writer.written if f < result.total)
        yield client, writer


def _close(client, cluster) -> None:
    client.close()
    if cluster is not None:
        cluster.close()


#: Flights submitted ahead of the finished ones, per worker: the cluster stays
#: busy while the driver holds only this window of rows and futures.
WINDOW_PER_WORKER = 8


def _fly_all(client, prepared: _Prepared, writer: DatasetWriter, result: CampaignResult, limit: int | None, *,
             progress: bool, batch_size: int | None, flush_seconds: float, on_row) -> None:
    """Phase 4, the flights: submit the missing rows, a window at a time, and write their
    results as they finish; phase 5, the end: the last rows written and the times taken
    (:meth:`_Flights.finish`), or on Ctrl-C every finished row saved (:meth:`_Flights.salvage`)
    and :class:`CampaignInterrupted`."""
    flights = _Flights(client, prepared, writer, result, limit, progress=progress, batch_size=batch_size,
                       flush_seconds=flush_seconds, on_row=on_row)
    try:
        flights.fill()
        for future in flights.ahead:
            flights.take(future)
        flights.finish()
    except KeyboardInterrupt:
        flights.salvage()
        raise CampaignInterrupted(result) from None
    finally:
        flights.cancel()


class _Flights:
    """The flights of one run in flight: the rows still to submit, the window of futures
    submitted ahead (``outstanding``, in completion order ``ahead``), one synthesis task
    per distinct key, and the finished rows not yet written (``pending``)."""

    def __init__(self, client, prepared: _Prepared, writer: DatasetWriter, result: CampaignResult,
                 limit: int | None, *, progress: bool, batch_size: int | None, flush_seconds: float, on_row):
        from distributed import as_completed

        self.client, self.prepared, self.writer, self.result = client, prepared, writer, result
        self.flush_seconds, self.on_row = flush_seconds, on_row
        self.todo = (r for r in prepared.iter_rows(limit) if r["flight"] not in writer.written)
        self.bar = Progress(result.total - result.skipped, enabled=progress)
        self.pending: list[dict] = []
        self.batch = batch_size or max(1, min(100, (result.total - result.skipped) // 20))
        self.outstanding: dict = {}
        result.workers = len(client.scheduler_info().get("workers", {}))
        self.window = max(64, WINDOW_PER_WORKER * max(1, result.workers), 2 * self.batch)
        self.names = _env_name_of(prepared)
        self.tag = prepared.digest[:10]
        self.syntheses: dict = {}
        self.ahead = as_completed()
        self.t0 = self.last_flush = time.perf_counter()

    def submit_next(self) -> bool:
        """Submit the next row's flight (and its synthesis, the first time); False when none is left."""
        r = next(self.todo, None)
        if r is None:
            return False
        key = (r["environment"], r["mission"], r["objective"], r["budget"], r.get("sensing", "projector"),
               r.get("team"))
        if key not in self.syntheses:
            env = self.prepared.environments[self.names[r["environment"]]]
            self.syntheses[key] = self.client.submit(synthesize_once, env, *key[1:],
                                                     key=f"synthesis-{self.tag}-{len(self.syntheses)}", pure=False)
            self.result.syntheses = len(self.syntheses)
        f = self.client.submit(fly, self.syntheses[key], r, self.prepared.spec.timeout_s,
                               key=f"flight-{self.tag}-{r['flight']}", pure=False)
        self.outstanding[f.key] = f
        self.ahead.add(f)
        return True

    def fill(self) -> None:
        """Submit the first window of flights."""
        self.t0 = time.perf_counter()
        for _ in range(self.window):
            if not self.submit_next():
                break
        self.last_flush = time.perf_counter()

    def take(self, future) -> None:
        """A finished flight: submit the next, count its row, write a batch when due."""
        row, seconds = future.result()
        self.outstanding.pop(future.key, None)
        future.release()
        self.submit_next()
        result, now = self.result, time.perf_counter()
        if result.done == 0:
            result.first_result = now - self.t0
        result.done += 1
        result.simulate_seconds += seconds
        result.failed += row["status"] == "failed"
        result.errors += row["status"] == "error"
        result.times.append(now - self.t0)
        self.pending.append(row)
        if self.on_row is not None:
            self.on_row(row)
        if len(self.pending) >= self.batch or now - self.last_flush >= self.flush_seconds:
            self.writer.write(self.pending)
            self.pending, self.last_flush = [], now
        self.bar.update(result.done, result.failed + result.errors)

    def finish(self) -> None:
        """Every flight done: the last rows written, the wall time and the final progress line."""
        self.writer.write(self.pending)
        self.pending = []
        self.result.wall = time.perf_counter() - self.t0
        self.bar.update(self.result.done, self.result.failed + self.result.errors, final=True)

    def salvage(self) -> None:
        """Ctrl-C: every row that has finished, processed or not, is saved."""
        for f in self.outstanding.values():
            if f.status == "finished":
                try:
                    row, _ = f.result(timeout=1)
                except Exception:  # pragma: no cover - lost with its worker
                    continue
                if row["flight"] not in self.writer.written and all(row["flight"] != p["flight"] for p in self.pending):
                    self.pending.append(row)
                    self.result.done += 1
        self.writer.write(self.pending)

    def cancel(self) -> None:
        """The futures still outstanding are cancelled (an interrupted or failed run)."""
        for f in self.outstanding.values():
            f.cancel()
