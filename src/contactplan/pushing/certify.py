"""Stage 5, certify: the lower bound of the plan, what it covers, and how far to trust it.

The bound is L = min_b L_b of the relaxed parts (:mod:`contactplan.pushing.bounds`); with
``path_bound_max_paths`` N, where the graphs hold at most N paths, it is max(L, P) with
P = min_p R_p the least convex-restriction cost over every path p
(:func:`~contactplan.gcs.shortest_path.path_bound`): both bound every plan, P ≥ L up to solver
tolerance. The plan file's ``certificate`` states the problem class the bound covers, its
kind, the solver statuses behind it and what is flagged about it, and the gap without the
constant cost terms:

    gap_variable = (J − L) / (L − C n),

J the plan's cost, C the constant cost per contact and n the plan's contacts: L − C n bounds
the variable part of the cost of every plan with at most n contacts.
"""

from __future__ import annotations

import logging
import math
import time
from collections import Counter
from dataclasses import dataclass, replace

from contactplan.gcs.shortest_path import certified_cost, count_paths, path_bound
from contactplan.pushing.bounds import Relaxed
from contactplan.pushing.certificate_terms import BoundKind, bound_kind_of, is_exact, status_label
from contactplan.pushing.config import CertifyOptions
from contactplan.pushing.graph import SOURCE, TARGET
from contactplan.pushing.refine import Refined
from contactplan.pushing.rounding import Rounded, gap
from contactplan.relax.solvers import SolverChoice

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Certified:
    """Stage 5's result.

    Attributes:
        lower_bound: the certified lower bound L.
        kind: its kind.
        bounds: {"relaxation": L of the parts, "paths": P or None, ...}.
        certificate: the plan file's ``certificate`` (PLAN_FORMAT.md).
        document: the plan file.
        flags: what limits the certificate: empty when the bound is valid at any solver
            tolerance (a dual bound; an inexact solve only loosens it, and shows in the
            solver statuses).
        time_s: wall-clock time of the stage.
    """

    lower_bound: float
    kind: BoundKind
    bounds: dict
    certificate: dict
    document: dict
    flags: tuple[str, ...]
    time_s: float


def _path_bound(relaxed: Relaxed, rounded: Rounded, options: CertifyOptions, solver: SolverChoice, threads: int) -> tuple[dict, object]:
    """stats["bounds"] and the :class:`~contactplan.gcs.shortest_path.PathBound` (None where
    not computed). Restrictions solved while rounding (in the plain graphs) are reused."""
    L = relaxed.lower_bound
    bounds: dict = {"relaxation": L, "paths": None}
    if not options.path_bound_max_paths:
        return bounds, None
    graphs = [p.graph for p in relaxed.ranked]
    bounds["path_count"] = paths = sum(count_paths(graph, SOURCE, TARGET) for graph in graphs)
    if paths > options.path_bound_max_paths:
        log.info("certify: %d paths > path_bound_max_paths = %d, keeping the relaxation's bound", paths, options.path_bound_max_paths)
        return bounds, None
    known = {}
    for c in rounded.candidates:
        cost = certified_cost(math.inf if c.restriction_cost is None else c.restriction_cost, c.restriction_status)
        if cost is not None:
            known[c.path] = cost
    plain = {id(graph) for graph in relaxed.graph.graphs}
    parts = [
        path_bound(graph, SOURCE, TARGET, solver, known=known if id(graph) in plain else {}, fallback=L, threads=threads)
        for graph in graphs
    ]
    least = min(parts, key=lambda r: r.lower_bound)  # every path lies in one graph
    result = replace(least, **{f: sum(getattr(r, f) for r in parts) for f in ("paths", "solved", "infeasible", "failed", "solve_time_s")})
    bounds.update(
        paths=result.lower_bound,
        best_path=list(result.best_path) if result.best_path else None,
        solved=result.solved,
        infeasible=result.infeasible,
        failed=result.failed,
    )
    log.info("certify: path bound %.5g (relaxation %.5g) in %.1f s, %d restrictions failed", result.lower_bound, L, result.solve_time_s, result.failed)
    return bounds, result


def _flags(relaxed: Relaxed, kind: BoundKind, solver: SolverChoice, paths) -> list[str]:
    flags = []
    # An inexact stop loosens a dual bound but leaves it valid; a primal objective it may not bound.
    inexact = Counter(p.status for p in relaxed.parts if p.solution is not None and not p.kind.rigorous and not is_exact(p.solution.status))
    if inexact:
        flags.append("relaxations of parts stopped inexactly, their primal objectives uncertified: " + ", ".join(f"{s} ×{n}" for s, n in inexact.items()))
    if kind is BoundKind.PRIMAL:
        flags.append(f"the bound is the relaxation's primal objective, valid to the solver's tolerance {solver.tolerance:g}")
    if kind is BoundKind.PATH and not bound_kind_of(paths).rigorous:
        flags.append(f"the path bound is the least restriction's primal objective, valid to the solver's tolerance {solver.tolerance:g}")
    screened = [p.label for p in relaxed.parts if p.screened and p.solution is not None and not p.kind.rigorous]
    if screened:
        flags.append(f"{len(screened)} parts bounded at the screening tolerance, lowered by a fixed slack")
    if paths is not None and paths.failed:
        flags.append(f"{paths.failed} restrictions of the path bound failed (the relaxation's bound stands in for them)")
    return flags


def certify(refined: Refined, options: CertifyOptions, solver: SolverChoice, threads: int) -> Certified:
    """Certify the plan of ``refined`` (module docstring).

    Raises:
        ValueError: ``refined`` holds no plan.
    """
    started = time.perf_counter()
    relaxed, rounded = refined.relaxed, refined.rounded
    if rounded.best is None:
        raise ValueError("nothing to certify: no plan was found")
    bounds, paths = _path_bound(relaxed, rounded, options, solver, threads)
    L, kind = relaxed.lower_bound, relaxed.kind
    if paths is not None and paths.lower_bound > L:
        L, kind = paths.lower_bound, BoundKind.PATH
    best = rounded.best
    cost = best.cost
    contacts = sum(name.startswith("face_") for name in best.polished.path)
    constant = relaxed.problem.config.costs.contact_cost * contacts
    variable = L - constant
    flags = _flags(relaxed, kind, solver, paths)
    failed = sum(c.restriction_status == "numerical_error" for c in rounded.candidates)
    if failed:  # every method of contactplan.gcs.restriction failed on these paths
        flags.append(f"{failed} drawn paths dropped: their restriction failed numerically under every solver")
    certificate = {
        **best.document["certificate"],
        "bound_kind": kind.value,
        "solver": {"name": solver.name, "tolerance": solver.tolerance},
        "solver_statuses": {
            "relaxation": dict(Counter(relaxed.statuses.values())),
            "restriction": status_label(best.restriction.status),
            "nlp": f"{best.polished.solver}:{best.polished.status.value}",
        },
        "flags": flags,
        "contacts": contacts,
        "constant_cost": constant,
        "gap_variable": (cost - L) / variable if variable > 0 else None,
    }
    document = {**best.document, "lower_bound": L, "gap": gap(cost, L), "certificate": certificate}
    return Certified(L, kind, bounds, certificate, document, tuple(flags), time.perf_counter() - started)
