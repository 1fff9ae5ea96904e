"""Issue 9 speed: our max-probability and expected-distance solvers against
Storm's sparse engine on grid-world MDP products, in the same run.

The model: an N x N grid; four moves (1 m each) that go where intended with
probability 0.8 and slip sideways with 0.1 each (a move into the border stays);
the mission "visit the pickup corner, then the goal corner" (a two-state
automaton, so the product has 2 N^2 states); for max-probability some cells
are traps (5 %; absorbing, the mission fails), for expected-distance there are none
(acceptance is almost sure).  The same model is given to Storm as a PRISM
program with variables x, y, q; Storm's time is its model checking only
(``stormpy.model_checking``: its graph pre-computations and value iteration),
not parsing or building; ours is the whole solver from the structure (its
solver view ``Arrays``, the graph pre-computations, the component-by-component
solve, the policy, and the policy's other figure: for max-probability its exact
expected distance, which Storm does not compute), so ours times a little more.

Run::

    PYTHONPATH=. .venv/bin/python benchmarks/bench_probabilistic.py            # 10^4 .. 10^6 transitions
    PYTHONPATH=. .venv/bin/python benchmarks/bench_probabilistic.py --sizes 204 646 --repeat 1   # 10^6, 10^7
    ... --sizes 646 --repeat 1 --objectives max-probability --storm-minutes 25   # Storm stopped after 25 min

Prints one row per (size, objective): transitions, our time, Storm's time, the
ratio ours/Storm, both values (they must agree to Storm's precision), and the
memory each used: every run is a forked child process, and its memory is its
peak resident set less what it had when forked (ours: the solver's working
memory; Storm's: parsing, building and checking the model).  The solvers'
numba kernels are compiled (or loaded from numba's on-disk cache) once per
process, by the warm-up before any timing, as a user's first solve in a
process pays it once; that one-time cost is measured first, in fresh
processes, and printed on its own line.
"""

from __future__ import annotations

import argparse
import multiprocessing
import resource
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from quadlab.io.writing import write_text
from quadlab.objectives.stochastic import expected_distance, max_probability
from quadlab.structure import TransitionStructure

MOVES = ((1, 0), (-1, 0), (0, 1), (0, -1))  # E, W, N, S


def traps_of(N: int, seed: int = 0, density: float = 0.05) -> np.ndarray:
    rng = np.random.default_rng(seed)
    t = rng.random((N, N)) < density
    t[0, 0] = t[0, N - 1] = t[N - 1, 0] = False  # start, pickup, goal (as [x, y])
    return t


def grid_structure(N: int, traps: np.ndarray | None) -> TransitionStructure:
    """The product as a generic structure; state (q, y, x) -> (q * N + y) * N + x."""
    n = 2 * N * N
    idx = np.arange(n)
    q, y, x = idx // (N * N), (idx // N) % N, idx % N
    final = (q == 1) & (x == 0) & (y == N - 1)
    trap = np.zeros(n, dtype=bool) if traps is None else traps[x, y]
    live = ~final & ~trap
    states = np.flatnonzero(live)
    slot_state = np.repeat(states, 4)
    move = np.tile(np.arange(4), len(states))
    dx = np.array([m[0] for m in MOVES])[move]
    dy = np.array([m[1] for m in MOVES])[move]
    sx, sy, sq = x[slot_state], y[slot_state], q[slot_state]
    outs = []
    for ox, oy in ((dx, dy), (-dy, dx), (dy, -dx)):  # intended, slip left, slip right
        nx_ = np.clip(sx + ox, 0, N - 1)
        ny_ = np.clip(sy + oy, 0, N - 1)
        nq = np.where((sq == 1) | ((nx_ == N - 1) & (ny_ == 0)), 1, 0)
        outs.append((nq * N + ny_) * N + nx_)
    succ = np.stack(outs, axis=1).reshape(-1)
    prob = np.tile([0.8, 0.1, 0.1], len(slot_state))
    counts = np.bincount(slot_state, minlength=n) if len(slot_state) else np.zeros(n, np.int64)
    return TransitionStructure.from_successors(
        slot_ptr=np.concatenate([[0], np.cumsum(counts)]).astype(np.int64),
        slot_weight=np.ones(len(slot_state)),
        succ_ptr=np.arange(0, 3 * len(slot_state) + 1, 3, dtype=np.int64),
        succ=succ.astype(np.int64),
        succ_prob=prob,
        initial=np.array([0]),
        initial_prob=np.array([1.0]),
        final=final,
    )


def grid_prism(N: int, traps: np.ndarray | None) -> str:
    """The same model as a PRISM program (x, y, q)."""
    trap_cells = [] if traps is None else [(int(a), int(b)) for a, b in zip(*np.nonzero(traps))]
    trap = " | ".join(f"(x={a}&y={b})" for a, b in trap_cells) or "false"
    lines = ["mdp", f"formula trap = {trap};", f"formula goal = q=1 & x=0 & y={N - 1};", "module grid",
             f"  x : [0..{N - 1}] init 0;", f"  y : [0..{N - 1}] init 0;", "  q : [0..1] init 0;"]

    def upd(ox: str, oy: str) -> str:
        nx_ = f"min(max(x{ox},0),{N - 1})"
        ny_ = f"min(max(y{oy},0),{N - 1})"
        return f"(x'={nx_})&(y'={ny_})&(q'=(q=1|({nx_}={N - 1}&{ny_}=0))?1:0)"

    def off(d: int) -> str:
        return "" if d == 0 else f"{d:+d}"

    for k, (dx, dy) in enumerate(MOVES):
        parts = []
        for (ox, oy), p in (((dx, dy), "0.8"), ((-dy, dx), "0.1"), ((dy, -dx), "0.1")):
            parts.append(f"{p}:{upd(off(ox), off(oy))}")
        lines.append(f"  [m{k}] !goal & !trap -> " + " + ".join(parts) + ";")
    lines += ["endmodule", 'label "accepting" = goal;', 'rewards "distance"', "  [m0] true : 1;", "  [m1] true : 1;",
              "  [m2] true : 1;", "  [m3] true : 1;", "endrewards"]
    return "\n".join(lines) + "\n"


def _rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * resource.getpagesize() / 2**20


def _child(conn, fn, args):
    start = _rss_mb()
    out = fn(*args)
    conn.send((out, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024 - start))
    conn.close()


def in_child(fn, *args, timeout: float | None = None):
    """``fn(*args)`` in a forked child process: its result and the child's memory
    (MB); None when it is not done after ``timeout`` seconds (the child is then
    stopped)."""
    ctx = multiprocessing.get_context("fork")
    here, there = ctx.Pipe(duplex=False)
    p = ctx.Process(target=_child, args=(there, fn, args))
    p.start()
    if timeout is not None and not here.poll(timeout):
        p.terminate()
        p.join()
        return None
    out = here.recv()
    p.join()
    return out


def our_time(solver, S):
    t = time.perf_counter()
    r = solver(S)
    return time.perf_counter() - t, r.value


def storm_time(text: str, prop: str, folder: Path):
    import stormpy

    path = folder / "grid.prism"
    write_text(path, text)
    prog = stormpy.parse_prism_program(str(path))
    props = stormpy.parse_properties(prop, prog)
    model = stormpy.build_model(prog, props)
    t = time.perf_counter()
    res = stormpy.model_checking(model, props[0])
    dt = time.perf_counter() - t
    return dt, float(res.get_value(model.initial_states[0])), model.nr_transitions


_STARTUP = """
import time
from benchmarks.bench_probabilistic import grid_structure
from quadlab.objectives.stochastic import expected_distance, max_probability
S = grid_structure(4, None)
t = time.perf_counter(); max_probability(S); expected_distance(S); first = time.perf_counter() - t
t = time.perf_counter(); max_probability(S); expected_distance(S); second = time.perf_counter() - t
print(first - second)
"""


def kernel_startup() -> tuple[float, float]:
    """The one-time cost of the solvers' numba kernels in a fresh process (the
    first tiny solve less the second): with an empty cache (compiling), then
    with the cache that run left (loading)."""
    import os
    import subprocess

    root = Path(__file__).resolve().parent.parent
    out = []
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache, "PYTHONPATH": os.pathsep.join([str(root), os.environ.get("PYTHONPATH", "")])}
        for _ in range(2):
            run = subprocess.run([sys.executable, "-c", _STARTUP], cwd=root, env=env, capture_output=True, text=True, check=True)
            out.append(float(run.stdout.split()[-1]))
    return out[0], out[1]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[20, 65, 204], help="grid sides N (about 24 N^2 transitions)")
    ap.add_argument("--repeat", type=int, default=3, help="best of this many runs of each solver")
    ap.add_argument("--objectives", nargs="+", choices=["max-probability", "expected-distance"],
                    default=["max-probability", "expected-distance"], help="the objectives to run")
    ap.add_argument("--storm-minutes", type=float, default=None,
                    help="stop a Storm run (parsing, building, checking) not done after this many minutes")
    args = ap.parse_args(argv)
    import scipy.sparse.csgraph  # noqa: F401  (imported before timing: not part of a solve)
    import scipy.sparse.linalg  # noqa: F401

    startup = kernel_startup()
    # warm-up (imports, and the compiled kernels loaded from numba's cache, as a
    # process's first solve does once; reported above, not part of any timing)
    max_probability(grid_structure(4, None))
    expected_distance(grid_structure(4, None))
    try:
        import stormpy  # noqa: F401
        have_storm = True
    except ImportError:
        have_storm = False
        print("stormpy is not installed: our times only")
    print("command: PYTHONPATH=. .venv/bin/python benchmarks/bench_probabilistic.py --sizes "
          + " ".join(map(str, args.sizes)) + f" --repeat {args.repeat} --objectives " + " ".join(args.objectives)
          + ("" if args.storm_minutes is None else f" --storm-minutes {args.storm_minutes:g}"))
    print(f"numba kernels, first solve of a process less its second: {startup[0]:.2f} s compiling (empty cache), "
          f"{startup[1]:.2f} s loading them from the on-disk cache")
    print(f"{'N':>4} {'objective':<18} {'transitions':>12} {'ours (s)':>9} {'Storm (s)':>9} {'ratio':>6} {'ours':>14} {'Storm':>14}"
          f" {'ours MB':>8} {'Storm MB':>8}")
    with tempfile.TemporaryDirectory() as tmp:
        for N in args.sizes:
            for objective, traps, solver, prop in (
                ("max-probability", traps_of(N), max_probability, 'Pmax=? [F "accepting"]'),
                ("expected-distance", None, expected_distance, 'R{"distance"}min=? [F "accepting"]'),
            ):
                if objective not in args.objectives:
                    continue
                S = grid_structure(N, traps)
                runs = [in_child(our_time, solver, S) for _ in range(args.repeat)]
                best, value = min(r[0][0] for r in runs), runs[0][0][1]
                mem = max(r[1] for r in runs)
                limit = None if args.storm_minutes is None else 60 * args.storm_minutes
                sruns = [in_child(storm_time, grid_prism(N, traps), prop, Path(tmp), timeout=limit)
                         for _ in range(args.repeat)] if have_storm else []
                if sruns and any(r is None for r in sruns):
                    print(f"{N:>4} {objective:<18} {len(S.succ):>12} {best:>9.3f} {'-':>9} {'-':>6} {value:>14.9f} {'-':>14} {mem:>8.0f} {'-':>8}"
                          f"  (Storm not done after {args.storm_minutes:g} min)")
                elif sruns:
                    st, sv = min(r[0][0] for r in sruns), sruns[0][0][1]
                    smem = max(r[1] for r in sruns)
                    print(f"{N:>4} {objective:<18} {len(S.succ):>12} {best:>9.3f} {st:>9.3f} {best / st:>6.2f} {value:>14.9f} {sv:>14.9f} {mem:>8.0f} {smem:>8.0f}")
                else:
                    print(f"{N:>4} {objective:<18} {len(S.succ):>12} {best:>9.3f} {'-':>9} {'-':>6} {value:>14.9f} {'-':>14} {mem:>8.0f} {'-':>8}")
                sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
