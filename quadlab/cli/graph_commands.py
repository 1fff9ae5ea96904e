"""``quadlab graph``: the environment graph E (Sec. III-A)."""

from __future__ import annotations

import json

from quadlab.cli._common import check_outputs, limit_args, load_environment_from_args, say


def register(sub) -> None:
    g = sub.add_parser("graph", help="the environment graph E of an environment file")
    g.add_argument("env")
    limit_args(g, automaton=False)
    g.add_argument("--json", action="store_true", help="print one JSON object")
    g.add_argument("--figure", metavar="PNG", help="write the Fig. 2 picture")
    g.set_defaults(func=cmd_graph)


def cmd_graph(args) -> int:
    from quadlab.abstraction.environment_graph import edge_path, environment_graph

    check_outputs(figure=args.figure)
    env = load_environment_from_args(args)
    E = environment_graph(env)
    if args.figure:
        _figure_graph(env, E, args.figure)
    if args.json:
        edges = []
        for u, v in _edges_in_file_order(env, E):
            d = E.edges[u, v]
            edges.append({"u": u, "v": v, "weight": round(d["weight"], 9), "path": [list(p) for p in edge_path(E, u, v)]})
        out = {
            "environment": env.name,
            "inflation": env.robot.inflation,
            "regions": list(env.region_ids),
            "edges": edges,
            "missing": [list(m) for m in E.graph["missing"]],
        }
        print(json.dumps(out, indent=2))
        return 0
    lines = [f"environment graph E of {env.name}: {len(env.regions)} regions, {E.number_of_edges()} edges, "
             f"inflation h = {env.robot.inflation:.3f} m",
             f"{'u':>6} {'v':>6} {'weight (m)':>11}  path"]
    for u, v in _edges_in_file_order(env, E):
        path = edge_path(E, u, v)
        pts = " -> ".join(f"({x:.2f}, {y:.2f})" for x, y in path)
        lines.append(f"{u:>6} {v:>6} {E.edges[u, v]['weight']:>11.4f}  {pts}")
    for u, v in E.graph["missing"]:
        lines.append(f"{u:>6} {v:>6} {'none':>11}  (no path in the configuration space)")
    if args.figure:
        lines.append(f"figure written to {args.figure}")
    say("\n".join(lines))
    return 0


def _edges_in_file_order(env, E):
    order = {r: k for k, r in enumerate(env.region_ids)}
    pairs = [tuple(sorted((u, v), key=order.__getitem__)) for u, v in E.edges()]
    return sorted(pairs, key=lambda p: (order[p[0]], order[p[1]]))


def _figure_graph(env, E, path):
    import matplotlib

    matplotlib.use("Agg")
    from quadlab.viz.plotting import plot_environment_graph, save_figure

    save_figure(plot_environment_graph(env, E), path)
