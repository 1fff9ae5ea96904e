"""Helpers the benchmark scripts share (run as ``python benchmarks/bench_X.py``,
so this folder is on ``sys.path``)."""

import math
import time


def loglog_slope(xs, ys) -> float:
    """Least-squares slope of log(y) against log(x), over the points with a
    positive finite y (nan with fewer than two distinct x)."""
    pts = [(math.log(x), math.log(y)) for x, y in zip(xs, ys) if y > 0 and math.isfinite(y)]
    if len({x for x, _ in pts}) < 2:
        return float("nan")
    mx = sum(x for x, _ in pts) / len(pts)
    my = sum(y for _, y in pts) / len(pts)
    return sum((x - mx) * (y - my) for x, y in pts) / sum((x - mx) ** 2 for x, _ in pts)


def best_of(fn, repeat=3):
    """The shortest wall time of ``repeat`` calls of ``fn`` and the last result."""
    best, result = math.inf, None
    for _ in range(repeat):
        t = time.perf_counter()
        result = fn()
        best = min(best, time.perf_counter() - t)
    return best, result
