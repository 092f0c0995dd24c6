"""Relaxation solvers side by side: Drake's SolveShortestPath (Clarabel bundled in Drake)
against the GCS relaxation assembled as our own conic program and solved by the
``clarabel`` wheel (:mod:`contactplan.gcs.relaxation`), on the same branch graphs.

For every instance the branches are built as the planner builds them
(:func:`contactplan.pushing.build.build`, plain: the screening step, and with the
contact point localized), then each branch is relaxed by both methods one after the
other (paired), and once more by each method two at a time (threads). Recorded per
branch: build time of our program (assembly incl. parsing the vertex programs once per
instance), solve times, Drake's bound, our primal objective, our certified dual bound and
its correction, statuses.

    python benchmarks/relaxation_solvers.py --limit 2 --tolerance 1e-6
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

from runinfo import HERE, add_instance_arguments, selected_instances

OUT = HERE / "results" / "relaxation_solvers"


def _relax(graph, choice, method):
    from contactplan.errors import InfeasibleProblemError
    from contactplan.gcs.shortest_path import solve_relaxation
    from contactplan.pushing.graph import SOURCE, TARGET

    start = time.perf_counter()
    try:
        s = solve_relaxation(graph, SOURCE, TARGET, choice, preprocessing=False, method=method)
    except InfeasibleProblemError:
        return None, time.perf_counter() - start
    return s, time.perf_counter() - start


def _threads(graphs, choice, method):
    from concurrent.futures import ThreadPoolExecutor

    start = time.perf_counter()
    with ThreadPoolExecutor(2) as pool:
        list(pool.map(lambda g: _relax(g, choice, method), graphs))
    return time.perf_counter() - start


def run(args) -> list[dict]:
    from contactplan.pushing.build import build
    from contactplan.pushing.config import BuildOptions
    from contactplan.pushing.problem import PushingProblem
    from contactplan.pushing.instances import resolve_slider
    from contactplan.relax import SolverChoice

    descriptions, instances = selected_instances(args)
    rows = []
    for inst in instances:
        problem = PushingProblem(resolve_slider(inst.slider_name, descriptions.get(inst.slider_name)), inst.start, inst.goal)
        for localized in (False, True):
            branches = build(problem, BuildOptions(localize="all" if localized else "none")).graph.branches
            tol = args.tolerance if localized else 1e-4
            choice = SolverChoice(tolerance=tol)
            graphs = [b.graph for b in branches]
            for b in branches:
                drake, t_drake = _relax(b.graph, choice, "drake")
                conic, t_conic = _relax(b.graph, choice, "conic")
                rows.append(
                    {
                        "instance": inst.index, "slider": inst.slider_name, "branch": str(b.branch), "localized": localized, "tolerance": tol,
                        "drake_s": t_drake, "conic_s": t_conic,
                        "drake_bound": None if drake is None else drake.lower_bound,
                        "conic_primal": None if conic is None else conic.primal_objective,
                        "conic_bound": None if conic is None else conic.lower_bound,
                        "correction": None if conic is None else conic.correction,
                        "status": None if conic is None else str(conic.status),
                    }
                )
            rows.append({"instance": inst.index, "slider": inst.slider_name, "branch": "all, 2 threads", "localized": localized, "tolerance": tol,
                         "drake_s": _threads(graphs, choice, "drake"), "conic_s": _threads(graphs, choice, "conic")})
    return rows


def summary(rows: list[dict]) -> str:
    lines = ["| set | branches | Drake s (median) | conic s (median) | ratio conic/Drake (median, paired) | 2 threads Drake s / conic s | max rel |primal − Drake| | median rel correction | max rel correction |", "|---|---|---|---|---|---|---|---|---|"]
    for localized in (False, True):
        one = [r for r in rows if r["localized"] == localized and r["branch"] != "all, 2 threads" and r["drake_bound"] is not None and r["conic_bound"] is not None]
        thr = [r for r in rows if r["localized"] == localized and r["branch"] == "all, 2 threads"]
        if not one:
            continue
        ratios = [r["conic_s"] / r["drake_s"] for r in one]
        agree = [abs(r["conic_primal"] - r["drake_bound"]) / abs(r["drake_bound"]) for r in one]
        corr = [r["correction"] / abs(r["conic_bound"]) for r in one]
        lines.append(
            f"| {'localized, tol %.0e' % one[0]['tolerance'] if localized else 'plain (screening), tol 1e-4'} | {len(one)} | {statistics.median(r['drake_s'] for r in one):.3f} | {statistics.median(r['conic_s'] for r in one):.3f} | "
            f"{statistics.median(ratios):.2f} | {sum(r['drake_s'] for r in thr):.2f} / {sum(r['conic_s'] for r in thr):.2f} | {max(agree):.1e} | {statistics.median(corr):.1e} | {max(corr):.1e} |"
        )
    infeasible = [r for r in rows if r["branch"] != "all, 2 threads" and (r["drake_bound"] is None) != (r["conic_bound"] is None)]
    lines.append(f"\nBranches where exactly one method found the relaxation infeasible: {len(infeasible)}")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_instance_arguments(parser)
    parser.add_argument("--tolerance", type=float, default=1e-6)
    args = parser.parse_args()
    rows = run(args)
    OUT.parent.mkdir(exist_ok=True)
    OUT.with_suffix(".json").write_text(json.dumps(rows, indent=1))
    table = summary(rows)
    OUT.with_suffix(".md").write_text(table + "\n")
    print(table)


if __name__ == "__main__":
    main()
