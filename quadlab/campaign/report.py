"""The campaign's report, from the dataset alone: ``summary.md``, the table and the figures.

:func:`summarize` groups the rows by each axis that varies and gives the
success rate (with a Wilson 95 % interval), flown over planned distance and
the percentiles of tracking error and obstacle clearance.  :func:`write_report`
writes ``summary.md`` and the figures into the campaign folder:

* ``success_by_AXIS.png``: success rate against each fault axis that varies,
  one curve per controller, with Wilson intervals;
* ``flown_vs_planned.png``: flown against planned distance, and the ratio's
  distribution;
* ``tracking_error_vs_noise.png``: tracking error against motion-capture noise,
  one curve per controller (median, with the 10th to 90th percentile);
* ``by_team.png`` (campaigns with a ``team`` axis): each team's flown distance,
  per vehicle, against its guaranteed worst case, and its makespan and least
  distance between two vehicles.

The ``team`` and ``cycles`` axes are grouped like the others when their campaign
has them; ``summary.md`` then adds a table of the teams' figures
(:func:`team_table`) and of the persistent flights' gaps (:func:`gap_table`).

Examples
--------
>>> lo, hi = wilson_interval(8, 10)
>>> round(lo, 4), round(hi, 4)
(0.4902, 0.9433)
"""

from __future__ import annotations

import math
from pathlib import Path

from quadlab.io.writing import atomic_path, write_text
from quadlab.campaign.dataset import read_rows
from quadlab.campaign.spec import FAULT_AXES

__all__ = ["AXES", "OPTIONAL_REPORT_AXES", "gap_table", "markdown_text", "summarize", "summary_markdown", "team_table",
           "wilson_interval", "write_report"]

#: The parameter columns a campaign varies, in the expansion order.
AXES = ("environment", "mission", "objective", "budget", "controller", "projector", "noise", "dropout", "latency",
        "gust")
#: Axes grouped only when the dataset has their column (their campaign file named them).
OPTIONAL_REPORT_AXES = ("team", "cycles")


def _axes(df) -> tuple[str, ...]:
    """The axes of the rows: :data:`AXES`, then the optional ones the rows carry."""
    return AXES + tuple(a for a in OPTIONAL_REPORT_AXES if a in df.columns)
#: z of the two-sided 95 % interval.
Z95 = 1.959963984540054


def wilson_interval(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (nan, nan for n = 0)."""
    if n <= 0:
        return math.nan, math.nan
    p = successes / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return max(0.0, centre - half), min(1.0, centre + half)


def _label(value) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "none"
    return f"{value:g}" if isinstance(value, float) else str(value)


def _prepared(df):
    df = df.copy()
    for axis in _axes(df):
        df[axis] = df[axis].astype(object).where(df[axis].notna(), None).map(_label)
    df["ratio"] = df["flown_distance"] / df["planned_distance"]
    return df


def varying_axes(df) -> list[str]:
    """The axes with more than one value in the rows."""
    return [a for a in _axes(df) if df[a].nunique(dropna=False) > 1]


def summarize(df) -> dict:
    """``{"all": stats, AXIS: {value: stats}}`` for every axis that varies; stats
    hold flights, successes, failed, errors, the success rate and its Wilson
    interval, and the percentiles of flown/planned, tracking error and clearance."""
    df = _prepared(df)
    out = {"all": _stats(df)}
    for axis in varying_axes(df):
        out[axis] = {value: _stats(g) for value, g in df.groupby(axis, sort=False)}
    return out


def _q(series, q):
    s = series.dropna()
    s = s[s.map(math.isfinite)] if len(s) else s
    return float(s.quantile(q)) if len(s) else math.nan


def _stats(g) -> dict:
    n = len(g)
    k = int((g["status"] == "success").sum())
    lo, hi = wilson_interval(k, n)
    return {"flights": n, "success": k, "failed": int((g["status"] == "failed").sum()),
            "errors": int((g["status"] == "error").sum()), "rate": k / n if n else math.nan, "low": lo, "high": hi,
            "ratio_p50": _q(g["ratio"], 0.5), "ratio_p90": _q(g["ratio"], 0.9),
            "error_p50": _q(g["max_tracking_error"], 0.5), "error_p90": _q(g["max_tracking_error"], 0.9),
            "clearance_p10": _q(g["min_obstacle_clearance"], 0.1), "clearance_min": _q(g["min_obstacle_clearance"], 0.0)}


_HEAD = ("flights", "success", "rate [95% CI]", "failed", "errors", "flown/planned p50", "p90",
         "track err p50 (cm)", "p90", "clearance p10 (m)", "min")


def _cells(s: dict) -> list[str]:
    def f(x, fmt):
        return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, fmt)

    rate = f"{f(s['rate'], '.1%')} [{f(s['low'], '.0%')}, {f(s['high'], '.0%')}]"
    return [str(s["flights"]), str(s["success"]), rate, str(s["failed"]), str(s["errors"]),
            f(s["ratio_p50"], ".3f"), f(s["ratio_p90"], ".3f"), f(s["error_p50"] * 100, ".2f"),
            f(s["error_p90"] * 100, ".2f"), f(s["clearance_p10"], ".3f"), f(s["clearance_min"], ".3f")]


#: HTML's special characters as entities; Markdown's (emphasis, code, links,
#: images, tables, strike-through) behind a backslash.
_MD_ENTITIES = {"&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;"}
_MD_SPECIAL = frozenset("\\`*_[]~|!#")


def markdown_text(text) -> str:
    """``text`` (a campaign's name, a path, a mission, any value from the input)
    as inert Markdown: no HTML tag, no link or image, no emphasis or code, no
    table cell break, on one line.

    Examples
    --------
    >>> markdown_text("<img src=x onerror=alert(1)> [c](javascript:alert(1)) a|b")
    '&lt;img src=x onerror=alert(1)&gt; \\\\[c\\\\](javascript:alert(1)) a\\\\|b'
    """
    out = []
    for c in str(text):
        if not c.isprintable():
            out.append(" ")
        elif c in _MD_ENTITIES:
            out.append(_MD_ENTITIES[c])
        elif c in _MD_SPECIAL:
            out.append("\\" + c)
        else:
            out.append(c)
    return "".join(out)


def summary_markdown(df, name: str = "campaign") -> str:
    """The summary as Markdown tables: all flights, then one table per varying axis."""
    summary = summarize(df)
    lines = [f"# Campaign {markdown_text(name)}", "",
             f"{summary['all']['flights']} flights: {summary['all']['success']} successful, "
             f"{summary['all']['failed']} failed, {summary['all']['errors']} errors.", ""]

    def table(title, key, groups):
        lines.extend([f"## {title}", "", "| " + " | ".join((key, *_HEAD)) + " |",
                      "|" + "---|" * (len(_HEAD) + 1)])
        for value, s in groups:
            lines.append("| " + " | ".join([markdown_text(value), *_cells(s)]) + " |")
        lines.append("")

    table("All flights", "", [("all", summary["all"])])
    for axis in _axes(df):
        if axis in summary:
            table(f"By {axis}", axis, summary[axis].items())
    for extra in (team_table(df), gap_table(df)):
        lines.extend(extra)
    return "\n".join(lines)


def _fmt(x, fmt: str) -> str:
    return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, fmt)


def team_table(df) -> list[str]:
    """``## Teams``: per team, its vehicles, flights, successes, the flown total
    distance (median), the guaranteed worst case, the makespan (median, simulated
    seconds) and the least distance between two vehicles (over its flights);
    no lines without a ``team`` column."""
    if "team" not in df.columns:
        return []
    lines = ["## Teams", "", "| team | vehicles | flights | success | flown (m) p50 | worst case J* (m) | "
             "makespan (s) p50 | min vehicle separation (m) |", "|---|---|---|---|---|---|---|---|"]
    for team, g in df.groupby("team", sort=False):
        wc = g["worst_case_distance"] if "worst_case_makespan" not in g else g["worst_case_distance"].fillna(
            g["worst_case_makespan"])
        cells = [markdown_text(team), str(int(g["vehicles"].iloc[0])), str(len(g)), str(int((g["status"] == "success").sum())),
                 _fmt(_q(g["flown_distance"], 0.5), ".3f"), _fmt(_q(wc, 0.5), ".3f"),
                 _fmt(_q(g["makespan_s"], 0.5), ".2f") if "makespan_s" in g else "-",
                 _fmt(_q(g["min_vehicle_separation"], 0.0), ".3f") if "min_vehicle_separation" in g else "-"]
        lines.append("| " + " | ".join(cells) + " |")
    return [*lines, ""]


def gap_table(df) -> list[str]:
    """``## Gaps``: per mission and ``cycles``, the flights, the largest flown gap
    (median and largest over the flights) and the guaranteed worst-case gap (m);
    no lines without a ``cycles`` column."""
    if "cycles" not in df.columns:
        return []
    lines = ["## Gaps", "", "| mission | cycles | flights | success | largest flown gap (m) p50 | max | "
             "worst-case gap (m) |", "|---|---|---|---|---|---|---|"]
    largest = df["gaps"].map(lambda gs: max(gs) if gs is not None and len(gs) else math.nan)
    for (mission, cycles), g in df.assign(largest=largest).groupby(["mission", "cycles"], sort=False):
        wc = g["worst_case_gap"] if "worst_case_gap" in g else g["largest"] * math.nan
        lines.append("| " + " | ".join([markdown_text(mission), str(int(cycles)), str(len(g)),
                                         str(int((g["status"] == "success").sum())), _fmt(_q(g["largest"], 0.5), ".3f"),
                                         _fmt(_q(g["largest"], 1.0), ".3f"), _fmt(_q(wc, 0.5), ".3f")]) + " |")
    return [*lines, ""]


# --------------------------------------------------------------------------- figures


def _plt():
    """pyplot; headless (Agg) unless pyplot is already in use (a notebook's inline backend)."""
    import sys

    import matplotlib

    if "matplotlib.pyplot" not in sys.modules:
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _safe(text: str) -> str:
    """Text for matplotlib without mathtext (``$``) or control characters."""
    return "".join(c if c.isprintable() else " " for c in str(text)).replace("$", r"\$")


def _order(values):
    def key(v):
        try:
            return (0, float(v), "")
        except ValueError:
            return (0 if v == "none" else 1, -math.inf if v == "none" else 0.0, v)

    return sorted(set(values), key=key)


def _gust_text(label: str) -> str:
    """A gust value as a reader reads it: ``no gust``, or ``(0, 2.5) N, 6-6.5 s``."""
    if label in ("none", "None", ""):
        return "no gust"
    try:
        start, duration, *force = (float(x) for x in str(label).split(","))
    except ValueError:
        return _safe(label)
    return f"({', '.join(f'{f:g}' for f in force)}) N, {start:g}-{start + duration:g} s"


def _value_text(axis: str, value) -> str:
    return _gust_text(value) if axis == "gust" else _safe(value)


def plot_success_by(df, axis: str):
    """Success rate against ``axis``, one curve per controller, Wilson 95 % intervals;
    every flight counts (a failed or errored flight is one without success)."""
    plt = _plt()
    df = _prepared(df)
    xs = _order(df[axis])
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    controllers = _order(df["controller"])
    for j, c in enumerate(controllers):
        g = df[df["controller"] == c]
        rates, lows, highs, pos = [], [], [], []
        for i, x in enumerate(xs):
            h = g[g[axis] == x]
            if not len(h):
                continue
            k = int((h["status"] == "success").sum())
            lo, hi = wilson_interval(k, len(h))
            p = k / len(h)
            rates.append(p)
            lows.append(p - lo)
            highs.append(hi - p)
            pos.append(i + (j - (len(controllers) - 1) / 2) * 0.08)
        ax.errorbar(pos, rates, yerr=[lows, highs], marker="o", capsize=4, label=_safe(c))
    ax.set_xticks(range(len(xs)), [_value_text(axis, x) for x in xs])
    ax.set_ylim(-0.05, 1.05)
    ax.set_xlabel(_safe(axis) + {"noise": " (m)", "latency": " (s)", "dropout": " (probability)",
                                 "gust": ": force (fx, fy) and when"}.get(axis, ""))
    ax.set_ylabel("success rate (Wilson 95% interval)")
    ax.set_title(_safe(f"success rate by {axis} ({len(df)} flights, failed and errored included)"), fontsize=10)
    ax.legend(title="controller")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


#: How each status is drawn in the flown-against-planned scatter.
_STATUS_STYLE = {"success": ("tab:green", "o"), "failed": ("tab:red", "X"), "error": ("black", "s")}


def _left_out(df, flown) -> list[str]:
    """Why the flights of ``df`` that are not in ``flown`` are left out, by status."""
    rest = df[~df.index.isin(flown.index)]
    return [f"{len(g)} {status} flight{'s' if len(g) != 1 else ''} without a flown or planned distance"
            for status, g in rest.groupby("status")]


def plot_flown_vs_planned(df):
    """Flown against planned distance (each flight with both distances, whatever
    its status), and the ratio's histogram; what cannot be drawn is counted in
    the figure with the reason."""
    plt = _plt()
    df = _prepared(df)
    flown = df[df["flown_distance"].notna() & df["planned_distance"].notna()]
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.6))
    for status in _order(df["status"]):
        colour, marker = _STATUS_STYLE.get(status, ("tab:purple", "D"))
        g = flown[flown["status"] == status]
        drawn, total = len(g), int((df["status"] == status).sum())
        a.scatter(g["planned_distance"], g["flown_distance"], s=22 if marker == "o" else 40, alpha=0.75,
                  color=colour, marker=marker,
                  label=_safe(f"{status} ({drawn} of {total})" if drawn < total else f"{status} ({total})"))
    if len(flown):
        hi = float(max(flown["planned_distance"].max(), flown["flown_distance"].max())) * 1.05
        a.plot([0, hi], [0, hi], "k--", lw=1, label="flown = planned")
    a.set_xlabel("planned distance (m)")
    a.set_ylabel("flown distance (m)")
    a.legend(title=f"status ({len(df)} flights)")
    a.grid(alpha=0.3)
    with_ratio = flown[flown["planned_distance"] > 0]
    ratio = with_ratio["ratio"]
    b.hist(ratio, bins=max(5, min(40, len(ratio) // 2 or 1)), color="tab:blue", alpha=0.8)
    b.axvline(1.0, color="k", ls="--", lw=1)
    b.set_xlabel("flown / planned")
    b.set_ylabel("flights")
    from matplotlib.ticker import MaxNLocator

    b.yaxis.set_major_locator(MaxNLocator(integer=True))
    b.set_title(f"{len(ratio)} flights with a planned distance > 0", fontsize=9)
    notes = _left_out(df, flown)
    zero = len(flown) - len(with_ratio)
    if zero:
        notes.append(f"{zero} flight{'s' if zero != 1 else ''} planned 0 m (e.g. aborted before a path): "
                     "in the scatter, not in the ratio")
    if notes:
        fig.text(0.5, 0.01, "left out: " + "; ".join(notes), ha="center", va="bottom", fontsize=8.5, color="0.25")
    fig.suptitle("flown against planned distance")
    fig.tight_layout(rect=(0, 0.05 if notes else 0, 1, 1))
    return fig


def plot_tracking_error_vs_noise(df):
    """Tracking error against motion-capture noise, one curve per controller,
    and per gust when the gust varies (the gusts are not pooled with calm flights)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.6, 4.4))
    prepared = _prepared(df)
    flown = prepared[prepared["max_tracking_error"].notna()]
    gusts = _order(prepared["gust"]) if prepared["gust"].nunique() > 1 else []
    dashes = ("-", "--", ":", "-.")
    groups = [(c, gust) for c in _order(flown["controller"].astype(str)) for gust in (gusts or [None])]
    for k, (c, gust) in enumerate(groups):
        sel = flown[(flown["controller"] == c) & ((flown["gust"] == gust) if gust is not None else True)]
        if not len(sel):
            continue
        g = sel.assign(noise=sel["noise"].astype(float)).groupby("noise")["max_tracking_error"]
        med, lo, hi = g.median(), g.quantile(0.1), g.quantile(0.9)
        x = med.index.to_numpy() * 1000 * (1 + 0.015 * (k - (len(groups) - 1) / 2))
        label = _safe(c) if gust is None else f"{_safe(c)}, {_gust_text(gust)}"
        ax.errorbar(x, med.to_numpy() * 100, yerr=[(med - lo).to_numpy() * 100, (hi - med).to_numpy() * 100],
                    marker="o", capsize=4, label=label,
                    linestyle=dashes[gusts.index(gust) % len(dashes)] if gust is not None else "-")
    ax.set_xlabel("motion-capture noise std (mm)")
    ax.set_ylabel("max tracking error (cm): median, p10-p90")
    ax.set_title("tracking error against noise" + (", by gust" if gusts else ""))
    left = len(prepared) - len(flown)
    if left:
        ax.text(0.99, 0.01, f"{left} flight{'s' if left != 1 else ''} without a tracking error (not flown) left out",
                transform=ax.transAxes, ha="right", va="bottom", fontsize=8, color="0.3")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(title="controller" + (", gust" if gusts else ""), fontsize=8)
    else:
        ax.text(0.5, 0.5, "no flight flew a path", ha="center", va="center", transform=ax.transAxes)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def _team_text(team: str) -> str:
    """A team as a tick label: one vehicle a line."""
    return "\n".join(_safe(v) for v in str(team).split(","))


def plot_by_team(df):
    """Per team (in the rows' order): the flown distance of its flights, split by
    vehicle (the mean of each vehicle's over the team's flown flights), with the
    guaranteed worst case J*; and the makespan of each flight (simulated seconds)
    with the least distance between two vehicles written above it."""
    from quadlab.viz.palette import VEHICLE_COLORS

    plt = _plt()
    teams = list(dict.fromkeys(df["team"]))
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.6))
    labelled: set[int] = set()
    for i, team in enumerate(teams):
        g = df[(df["team"] == team) & df["flown_distance"].notna()]
        if not len(g):
            continue
        split = [[x if x is not None and math.isfinite(x) else 0.0 for x in per] for per in g["vehicle_flown_distance"]]
        bottom = 0.0
        for j in range(max(map(len, split))):
            mean = sum(per[j] for per in split if j < len(per)) / len(split)
            a.bar(i, mean, bottom=bottom, width=0.6, color=VEHICLE_COLORS[j % len(VEHICLE_COLORS)],
                  label=None if j in labelled else f"vehicle {j + 1} of the team")
            labelled.add(j)
            bottom += mean
        wc = g["worst_case_distance"].dropna()
        if len(wc):
            a.plot([i - 0.35, i + 0.35], [float(wc.median())] * 2, color="black", lw=2,
                   label=None if -1 in labelled else "worst case J* (total distance)")
            labelled.add(-1)
        times = g["makespan_s"].dropna()
        b.scatter([i] * len(times), times, color="tab:blue", zorder=3)
        sep = g["min_vehicle_separation"].dropna()
        if len(times):
            b.annotate("one vehicle" if not len(sep) else f"closest {float(sep.min()):.2f} m", (i, float(times.max())),
                       textcoords="offset points", xytext=(0, 8), ha="center", fontsize=8.5)
    for ax in (a, b):
        ax.set_xticks(range(len(teams)), [_team_text(t) for t in teams], fontsize=8.5)
        ax.set_xlim(-0.6, len(teams) - 0.4)
        ax.set_xlabel("team (vehicle@start)")
        ax.grid(alpha=0.3, axis="y")
    a.set_ylabel("flown distance (m), all vehicles")
    a.set_title("distance flown, by vehicle (mean over flights)", fontsize=10)
    if labelled:
        a.set_ylim(0, a.get_ylim()[1] * 1.3)  # room for the legend above the bars
        a.legend(fontsize=8, loc="upper left", ncol=2)
    b.set_ylabel("makespan (simulated s to acceptance)")
    b.set_ylim(0, max(1.0, float(df["makespan_s"].max(skipna=True) or 0.0) * 1.2))
    b.set_title("makespan; least distance between two vehicles", fontsize=10)
    left = int(df["flown_distance"].isna().sum())
    if left:
        fig.text(0.5, 0.01, f"left out: {left} flight{'s' if left != 1 else ''} without a flown distance",
                 ha="center", va="bottom", fontsize=8.5, color="0.25")
    fig.tight_layout(rect=(0, 0.04 if left else 0, 1, 1))
    return fig


def _save(fig, path: Path) -> Path:
    plt = _plt()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    return path


def write_report(out: str | Path, name: str | None = None) -> dict:
    """Write ``summary.md`` and the figures of the campaign in ``out`` from its
    dataset alone; returns ``{"summary": markdown, "files": [paths]}``."""
    out = Path(out)
    df = read_rows(out / "flights.parquet")
    if name is None:
        from quadlab.campaign.folder import CampaignError, read_metadata

        try:
            name = str(read_metadata(out).get("name", out.name))
        except CampaignError:
            name = out.name  # the summary escapes whatever the name is
    text = summary_markdown(df, name)
    files = [write_text(out / "summary.md", text + "\n")]
    if not len(df):
        return {"summary": text, "files": files}
    prepared = _prepared(df)
    for axis in FAULT_AXES:
        if prepared[axis].nunique() > 1:
            files.append(_save(plot_success_by(df, axis), out / f"success_by_{axis}.png"))
    files.append(_save(plot_flown_vs_planned(df), out / "flown_vs_planned.png"))
    files.append(_save(plot_tracking_error_vs_noise(df), out / "tracking_error_vs_noise.png"))
    if {"team", "makespan_s", "vehicle_flown_distance"} <= set(df.columns):  # a team axis with a flown row
        files.append(_save(plot_by_team(df), out / "by_team.png"))
    return {"summary": text, "files": files}
