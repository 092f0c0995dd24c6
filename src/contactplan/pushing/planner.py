"""The planar pushing planner: build, relax, round, certify.

1. build   -- one vertex per contact mode; face modes relaxed to spectrahedra;
2. relax   -- the GCS convex relaxation: a certified lower bound and edge flows; on the
              ``tree``, one relaxation per branch of its first ``branch_depth`` contacts
              (two at a time), the bound the least of theirs;
3. round   -- paths drawn from the flows, the convex restriction on each, then a local
              NLP on the original non-convex constraints warm-started from it; every
              candidate plan is verified by the independent checker and the cheapest
              valid one is kept. If none is valid, or the plan's gap is above
              ``improvement_gap``, the relaxation is solved again without the contacts
              tried and the new paths are rounded (the bound stays the first one).
   refine -- if the gap is still above ``refine_gap``, the branches holding the least
              bound are localized again per whole contact sequence, the heading at their
              joints split into ``refine_sectors`` arcs (the bound rises), and
              the likeliest untried path of every part whose bound lies below the plan's
              cost is rounded (a sweep over the parts that may hold a cheaper plan).
4. bound  -- optionally (``path_bound_max_paths``), on a graph with few paths, the
              restriction of every path: their least cost replaces the relaxation's bound.
"""

from __future__ import annotations

import logging
import time
from collections import Counter
from dataclasses import asdict, replace

import numpy as np

from contactplan.errors import InfeasibleProblemError, SolverError
from contactplan.gcs.shortest_path import (
    RelaxedSolution,
    certified_cost,
    count_paths,
    path_bound,
    restrict_all,
    sample_paths,
    solve_relaxation,
    solve_relaxations,
)
from contactplan.pushing.checker import check_plan
from contactplan.pushing.branch_bounds import BranchRelaxation, refine_branches, relax_branches
from contactplan.pushing.graph import SOURCE, TARGET, ModeGraph, build_branches, build_mode_graph, plain_path
from contactplan.pushing.plan import Plan, physical_knots, problem_header
from contactplan.pushing.problem import PushingProblem
from contactplan.pushing.rounding import polish_all
from contactplan.relax.tightness import moment_eigenvalue_ratios, quadratic_equality_violations

log = logging.getLogger(__name__)


def _tightness(mg: ModeGraph, candidate) -> dict:
    """λ₂/λ₁ of every moment block and worst quadratic-equality violation on the path."""
    ratios, violations = [], {}
    for name in candidate.vertices:
        relaxation = mg.relaxations.get(name)
        if relaxation is None:
            continue
        prog = relaxation.program
        values = candidate.values[name]

        def get(variables, prog=prog, values=values):
            return values[prog.FindDecisionVariableIndices(np.ravel(variables))]

        ratios += moment_eigenvalue_ratios(get, relaxation.moment_blocks)
        for family, worst in quadratic_equality_violations(relaxation.original, get).items():
            violations[family] = max(violations.get(family, 0.0), worst)
    return {"eigenvalue_ratios": ratios, "max_eigenvalue_ratio": max(ratios, default=0.0), "equality_violation": violations}


def _drawn(graph, solution, count: int, seed: int) -> list[tuple[str, ...]]:
    """Up to ``count`` distinct paths drawn from ``solution``'s flows, most likely first, as
    paths of the plain branches (:func:`~contactplan.pushing.graph.plain_path`)."""
    paths = []
    for path in map(plain_path, sample_paths(graph, SOURCE, TARGET, solution, count, seed)):
        if path not in paths:
            paths.append(path)
    return paths


class PushingPlanner:
    """Plans a push for a :class:`PushingProblem` (see module docstring).

    Example:
        >>> plan = PushingPlanner().plan(problem)     # doctest: +SKIP
        >>> plan.lower_bound, plan.cost, plan.gap     # doctest: +SKIP
    """

    def plan(self, problem: PushingProblem) -> Plan:
        """Return the best checker-valid plan found.

        Raises:
            InfeasibleProblemError: the relaxation proves the goal unreachable.
            SolverError: the relaxation failed, or no rounded path gave a valid plan.
        """
        cfg = problem.config
        t0 = time.perf_counter()
        log.info("[1/3] building the mode graph for slider %r", problem.slider.name)
        branched = cfg.branch_depth > 0 and cfg.graph_layout == "tree"
        if branched:
            mg = ModeGraph.forest(build_branches(problem, cfg.branch_depth, localize=() if cfg.localize_lazily else None))
        else:
            mg = build_mode_graph(problem)
        t_build = time.perf_counter() - t0

        log.info("[2/3] solving the GCS relaxation (%d vertices, %d edges%s)", mg.size["vertices"], mg.size["edges"], f", {len(mg.branches)} branches" if branched else "")
        mg, relaxation, (relaxed, sources, branch_bounds, localize) = self._relax(problem, mg)
        t_relax = time.perf_counter() - t0 - t_build

        attempts: list[dict] = []
        best = None
        tried: set[tuple[str, ...]] = set()
        flows = sources
        budgets = [cfg.num_paths, 4 * cfg.num_paths] + [cfg.num_paths] * cfg.exclusion_rounds
        for round_index, budget in enumerate(budgets):
            if round_index >= 2:
                flows = self._exclude_tried(problem, mg, tried, f"exclusion {round_index - 1}")
                if not flows:
                    break
            log.info("[3/3] rounding: sampling up to %d paths (round %d)", budget, round_index + 1)
            best = self._round_new_paths(problem, mg, flows, budget, cfg.seed + round_index, tried, relaxed.lower_bound, attempts, best)
            if best is not None:
                break
        improvements = 0
        while best is not None and improvements < cfg.improvement_rounds and best[2]["gap"] > cfg.improvement_gap:
            improvements += 1
            log.info("[3/3] rounding: gap %.1f %% > %.1f %%, looking for a cheaper plan", 100 * best[2]["gap"], 100 * cfg.improvement_gap)
            flows = self._exclude_tried(problem, mg, tried, f"improvement {improvements}")
            if not flows:
                break
            seed = cfg.seed + len(budgets) + improvements
            best = self._round_new_paths(problem, mg, flows, cfg.num_paths, seed, tried, relaxed.lower_bound, attempts, best)
        for graph in mg.graphs:
            graph.allow_all()
        refined: dict = {}
        t_refine = 0.0
        if best is not None and cfg.refine_gap is not None and best[2]["gap"] > cfg.refine_gap:
            refined["bound_before"] = relaxed.lower_bound
            if relaxation is not None and relaxation.builder is not None:
                started = time.perf_counter()
                log.info("[3/3] rounding: gap %.1f %% > %.1f %%, refining the least branches (per contact sequence, %d heading arcs)", 100 * best[2]["gap"], 100 * cfg.refine_gap, cfg.refine_sectors)
                relaxed, sources, branch_bounds, localize = self._summary(refine_branches(problem, relaxation, cfg.refine_sectors))
                best = self._with_bound(best, relaxed.lower_bound)
                t_refine = time.perf_counter() - started
            if best[2]["gap"] > cfg.refine_gap:
                best, refined["swept"] = self._sweep(problem, mg, sources, tried, relaxed.lower_bound, attempts, best)
        t_round = time.perf_counter() - t0 - t_build - t_relax - t_refine
        if best is None:
            outcomes = Counter(a.get("nlp", f"restriction:{a['restriction']}") for a in attempts)
            raise SolverError(
                f"no rounded path gave a valid plan ({len(tried)} paths tried; outcomes "
                + ", ".join(f"{k} ×{n}" for k, n in outcomes.most_common())
                + ")",
                solver=cfg.nlp_solver,
                status="rounding_failed",
            )
        candidate, polished, document = best
        bounds = self._bounds(problem, mg, [graph for graph, _ in sources], relaxed.lower_bound, attempts, document)
        t_bound = time.perf_counter() - t0 - t_build - t_relax - t_round - t_refine
        document["stats"] = {
            "times": {"build": t_build, "relax": t_relax, "round": t_round, "refine": t_refine, "bound": t_bound, "total": time.perf_counter() - t0},
            "bounds": bounds,
            "branch_bounds": branch_bounds,
            "relaxation_status": relaxed.status,
            "improvement_rounds": improvements,
            "refined": refined,
            "restriction_cost": candidate.cost,
            "nlp_solver": polished.solver,
            "nlp_status": polished.status,
            "candidates": attempts,
            "problem_size": mg.size,
            "localize": localize,
            "tightness": _tightness(mg, candidate),
            "config": asdict(cfg),
        }
        plan = Plan(document)
        log.info(
            "plan: cost %.4g, lower bound %.4g, gap %.2f %%, modes %s",
            plan.cost,
            plan.lower_bound,
            100 * plan.gap,
            [m for m in plan.modes if m.startswith("face")],
        )
        return plan

    @staticmethod
    def _bounds(problem, mg, graphs, relaxation_bound: float, attempts: list[dict], document: dict) -> dict:
        """Lower bounds of the plan; with ``path_bound_max_paths`` the path bound replaces
        the relaxation's in ``document`` (lower_bound, gap) when the graph is small enough.

        ``graphs``: those the bound came from, holding every feasible path (a localized
        branch's copy where it was localized). Restrictions solved while rounding (in the
        plain branches) are reused for the plain ones; the larger of the two bounds is
        kept (both are valid; they differ by solver tolerance where they should agree).
        """
        cfg = problem.config
        bounds: dict = {"relaxation": relaxation_bound, "paths": None}
        if not cfg.path_bound_max_paths:
            return bounds
        paths = sum(count_paths(graph, SOURCE, TARGET) for graph in graphs)
        bounds["path_count"] = paths
        if paths > cfg.path_bound_max_paths:
            log.info("[bound] %d paths > path_bound_max_paths = %d, keeping the relaxation's bound", paths, cfg.path_bound_max_paths)
            return bounds
        known = {}
        for attempt in attempts:
            cost = certified_cost(attempt.get("restriction_cost", float("inf")), attempt["restriction"])
            if cost is not None:
                known[tuple(attempt["path"])] = cost
        log.info("[bound] convex restrictions of the %d paths (%d solved while rounding)", paths, len(known))
        plain = {id(graph) for graph in mg.graphs}
        parts = [
            path_bound(graph, SOURCE, TARGET, cfg.solver, known=known if id(graph) in plain else {}, fallback=relaxation_bound, threads=cfg.rounding_threads)
            for graph in graphs
        ]
        least = min(parts, key=lambda r: r.lower_bound)  # every path lies in one graph
        result = replace(
            least,
            paths=sum(r.paths for r in parts),
            solved=sum(r.solved for r in parts),
            infeasible=sum(r.infeasible for r in parts),
            failed=sum(r.failed for r in parts),
            solve_time_s=sum(r.solve_time_s for r in parts),
        )
        bound = max(relaxation_bound, result.lower_bound)
        bounds.update(
            paths=result.lower_bound,
            best_path=list(result.best_path) if result.best_path else None,
            solved=result.solved,
            infeasible=result.infeasible,
            failed=result.failed,
        )
        log.info(
            "[bound] %.5g (relaxation %.5g, +%.1f %%) in %.1f s, %d restrictions failed",
            bound,
            relaxation_bound,
            100 * (bound - relaxation_bound) / abs(relaxation_bound),
            result.solve_time_s,
            result.failed,
        )
        document["lower_bound"] = bound
        document["gap"] = (document["cost"] - bound) / abs(bound)
        return bounds

    @staticmethod
    def _relax(problem, mg):
        """The first relaxation: of the graph, or of the branches of a forest at once.

        Returns (the mode graph to round on, the :class:`BranchRelaxation` of its branches
        or None, and :meth:`_summary` of the relaxation). The bound of the branches is the
        least of theirs (the paths of the tree split among them); infeasible branches hold
        no path. With
        ``localize_lazily`` the branches holding the least bound are then localized
        (:func:`~contactplan.pushing.branch_bounds.relax_branches`); paths are drawn from
        their localized flows and restricted in the plain branch. If a branch fails
        numerically, the whole tree is built and relaxed instead.

        Raises:
            InfeasibleProblemError: every branch (or the graph) is infeasible.
            SolverError: the relaxation of the whole graph failed.
        """
        cfg = problem.config
        if mg.branches:
            try:
                relaxation = relax_branches(problem, mg.branches, cfg.branch_depth, cfg.localize_split)
            except SolverError as exc:
                log.warning("a branch failed (%s): relaxing the whole tree", exc)
                mg = build_mode_graph(problem)
            else:
                if all(p.solution is None for p in relaxation.parts):
                    raise InfeasibleProblemError("the GCS relaxation is infeasible in every branch: the goal cannot be reached", status="infeasible")
                return mg, relaxation, PushingPlanner._summary(relaxation)
        relaxed = solve_relaxation(mg.graph, SOURCE, TARGET, cfg.solver, preprocessing=cfg.graph_layout != "tree")
        return mg, None, (relaxed, [(mg.graph, relaxed)], {}, {"variables": list(mg.localize), "branches": []})

    @staticmethod
    def _summary(relaxation: BranchRelaxation):
        """(the relaxed solution holding the least bound, with the status of its part and
        the solve time of all, [(graph, solution)] of the feasible parts in the order of
        their bounds, {part label: bound}, {"variables": localized variables, "branches":
        labels of the localized parts}) of a relaxation of branches."""
        parts = relaxation.parts
        localized = {"variables": list(relaxation.localize), "branches": [p.label for p in parts if p.localized]}
        solved = sorted((p for p in parts if p.solution is not None), key=lambda p: p.bound)
        named = {p.label: p.bound for p in parts}
        best = solved[0].solution
        relaxed = RelaxedSolution(best.lower_bound, best.flows, best.result, sum(p.solution.solve_time_s for p in solved), best.status)
        least = sorted(named.items(), key=lambda kv: kv[1])[:4]
        log.info("%d parts, the least bounds: %s", len(parts), ", ".join(f"{name} {bound:.5g}" for name, bound in least))
        return relaxed, [(p.graph, p.solution) for p in solved], named, localized

    @staticmethod
    def _with_bound(best, lower_bound: float):
        """``best`` (candidate, polished, document) certified by ``lower_bound`` instead."""
        candidate, polished, document = best
        gap = (document["cost"] - lower_bound) / abs(lower_bound)
        log.info("[3/3] rounding: lower bound %.5g → %.5g, gap %.1f %%", document["lower_bound"], lower_bound, 100 * gap)
        return candidate, polished, {**document, "lower_bound": lower_bound, "gap": gap}

    @staticmethod
    def _exclude_tried(problem, mg, tried, label):
        """Relaxed flows with the last contact of every path tried so far forbidden.

        When no sampled path rounds to a valid plan (the SDP can accept a mode sequence
        the original problem cannot do), or the plan found is far above the bound (the
        SDP is loose on its path), the relaxation is solved again without the face
        vertices those paths ended their pushing in, so that the flows move to other
        contact sequences (in every branch of a forest). The lower bound of the plan
        stays the first one. Returns [(graph, solution)] to draw paths from, empty if no
        relaxation is left without them.
        """
        graphs = mg.graphs
        for path in tried:
            for name in [name for name in path if name.startswith("face_")][-1:]:
                for graph in graphs:
                    if name in graph.vertices:
                        graph.forbid_entering(name)
        log.info("[3/3] rounding: relaxation without the %d contact sequences tried (%s)", len(tried), label)
        cfg = problem.config
        try:
            solutions = solve_relaxations(graphs, SOURCE, TARGET, cfg.solver, cfg.relaxation_threads, preprocessing=False)
        except SolverError as exc:
            log.warning("no relaxation left after excluding the paths tried: %s", exc)
            return []
        ranked = sorted((s.lower_bound, k) for k, s in enumerate(solutions) if s is not None)
        if not ranked:
            log.warning("no relaxation left after excluding the paths tried: every one is infeasible")
        return [(graphs[k], solutions[k]) for _, k in ranked]

    def _round_new_paths(self, problem, mg, flows, budget, seed, tried, lower_bound, attempts, best):
        """Draw up to ``budget`` paths not tried before (added to ``tried``) from ``flows``,
        [(graph, relaxed solution)], the first graph's first, and round them on ``mg``."""
        paths: list[tuple[str, ...]] = []
        for graph, solution in flows:
            paths += [p for p in _drawn(graph, solution, budget, seed) if p not in tried and p not in paths]
            if len(paths) >= budget:
                break
        paths = paths[:budget]
        tried.update(paths)
        return self._round(problem, mg, lower_bound, paths, attempts, best)

    def _sweep(self, problem, mg, sources, tried, lower_bound, attempts, best):
        """Round the likeliest untried path of every part whose bound lies below the cost U
        of the plan in hand; returns (the best plan, the number of paths swept).

        A part with L_b ≥ U holds no cheaper plan, nor does a path whose restriction costs
        at least U (the restriction bounds the path's cost from below); of the rest, the
        ``num_paths`` cheapest restrictions are polished. Box 13: the first paths all come
        from the branches of contacts 2 → 3 (plan 27.38) while the cheapest plan, 24.12,
        pushes on faces 0 and 3 (benchmarks/RESULTS.md).
        """
        cfg = problem.config
        ceiling = best[1].cost
        paths: list[tuple[str, ...]] = []
        for graph, solution in sources:
            if solution.lower_bound >= ceiling:
                continue
            fresh = [p for p in _drawn(graph, solution, cfg.num_paths, cfg.seed) if p not in tried and p not in paths]
            paths += fresh[:1]
        tried.update(paths)
        log.info("[3/3] rounding: the likeliest untried path of %d parts below the plan's cost %.5g", len(paths), ceiling)
        return self._round(problem, mg, lower_bound, paths, attempts, best, limit=cfg.num_paths), len(paths)

    def _round(self, problem, mg, lower_bound, paths, attempts, best, limit: int | None = None):
        """Restrict, polish and check each path; return the best (candidate, polished, document).

        The restriction cost bounds a path's polished cost from below, so paths whose
        restriction is no cheaper than the best plan so far are not polished; with
        ``limit``, at most that many are, the cheapest restrictions first.
        """
        cfg = problem.config
        restricted = restrict_all([(mg.graph_of(p), p) for p in paths], cfg.solver, cfg.rounding_threads)
        candidates = sorted(restricted, key=lambda c: c.cost)
        bound = best[1].cost if best is not None else float("inf")
        hopeful = [c for c in candidates if np.isfinite(c.cost) and c.cost < bound][:limit]
        polished = dict(zip((c.vertices for c in hopeful), polish_all(problem, mg, hopeful, bound)))
        records = {}
        for candidate in candidates:
            attempt = records[candidate.vertices] = {"path": list(candidate.vertices), "restriction": candidate.status}
            attempts.append(attempt)
            if np.isfinite(candidate.cost):
                attempt["restriction_cost"] = candidate.cost
            result = polished.get(candidate.vertices)
            if result is not None and result.status != "NotSolved":
                attempt.update(nlp=f"{result.solver}:{result.status}", nlp_cost=result.cost)
        for candidate in sorted(hopeful, key=lambda c: polished[c.vertices].cost):
            result = polished[candidate.vertices]
            if not result.success or (best is not None and result.cost >= best[1].cost):
                break
            document = self._document(problem, mg, lower_bound, result)
            violations = check_plan(document)
            records[candidate.vertices]["checker_violations"] = len(violations)
            if violations:
                log.warning("path %s: plan fails the checker (%s)", candidate.vertices, violations[0].message)
                continue
            return candidate, result, document
        return best

    @staticmethod
    def _document(problem: PushingProblem, mg: ModeGraph, lower_bound: float, polished) -> dict:
        knots = physical_knots(problem, mg.modes, polished.values, polished.path)
        return {
            **problem_header(problem),
            "lower_bound": lower_bound,
            "cost": polished.cost,
            "gap": (polished.cost - lower_bound) / abs(lower_bound),
            "modes": list(polished.path[1:-1]),
            "knots": [k.to_json() for k in knots],
        }
