"""The GCS relaxation and restrictions solved through pydrake's ``GraphOfConvexSets``.

The restrictions of :mod:`~contactplan.gcs.shortest_path` are solved here; the relaxation
only for solvers other than Clarabel (whose certified relaxation is
:mod:`~contactplan.gcs.relaxation`), and by the relaxation benchmark to compare the two.
"""

from __future__ import annotations

import logging

from contactplan.relax.solvers import INFEASIBLE_STATUSES, SolverChoice, status_name

log = logging.getLogger(__name__)


def gcs_options(choice: SolverChoice, max_paths: int = 0, seed: int = 0):
    """Drake's GCS options for ``choice``. Clarabel keeps its own default of iterative
    refinement of the KKT solves: without it Clarabel 0.11.1 (bundled with Drake) panics
    in its PSD cone ("Eigval error") and aborts the process on some machines."""
    from pydrake.geometry.optimization import GraphOfConvexSetsOptions

    options = GraphOfConvexSetsOptions()
    options.convex_relaxation = True
    options.preprocessing = True
    options.max_rounded_paths = 0
    options.solver = choice.make()
    options.solver_options = choice.options()
    options.max_rounding_trials = max(100, 20 * max_paths)
    options.rounding_seed = seed
    options.flow_tolerance = 1e-5
    return options


def solver_word(result) -> str:
    """The solver's own status word, when its details expose one (e.g. Clarabel)."""
    try:
        return f" ({result.get_solver_details().status})"
    except (AttributeError, RuntimeError, TypeError):
        return ""


# Clarabel occasionally stops with NumericalError on these problems; each of these
# settings (measured on the failing instances) lets it through. They are tried in order.
CLARABEL_RETRIES = (
    ("iterative refinement", {"iterative_refinement_enable": 1}, True),
    ("more static regularization", {"iterative_refinement_enable": 1, "static_regularization_constant": 1e-7}, True),
    ("no equilibration", {"iterative_refinement_enable": 1, "equilibrate_enable": 0}, True),
    ("no GCS preprocessing", {"iterative_refinement_enable": 1}, False),
)


def solve_with_retries(choice: SolverChoice, solve, preprocessing: bool = True):
    """``solve(options)`` with the default settings, then with each of
    :data:`CLARABEL_RETRIES` (Clarabel only) until it succeeds or reports infeasibility;
    returns (result, status word, attempts). Without ``preprocessing`` the retry that only
    drops Drake's preprocessing is skipped."""
    from pydrake.solvers import ClarabelSolver

    retries = [("default settings", {}, True)] + (list(CLARABEL_RETRIES) if choice.name == "clarabel" else [])
    if not preprocessing:
        retries = [r for r in retries if r[2]]
    for label, settings, preprocess in retries:
        options = gcs_options(choice)
        options.preprocessing = preprocess and preprocessing
        for key, value in settings.items():
            options.solver_options.SetOption(ClarabelSolver.id(), key, value)
        result = solve(options)
        status = status_name(result)
        if result.is_success() or status in INFEASIBLE_STATUSES:
            break
        log.info("%s stopped with %s%s under %s", choice.name, status, solver_word(result), label)
    return result, status, len(retries)


def solve_shortest_path(graph, source: str, target: str, choice: SolverChoice, preprocessing: bool = True):
    """Drake's ``SolveShortestPath`` with ``convex_relaxation`` (and the retries above);
    returns (result, status word, attempts)."""
    mirror = graph.drake()
    return solve_with_retries(
        choice, lambda options: mirror.gcs.SolveShortestPath(mirror.vertices[source], mirror.vertices[target], options), preprocessing
    )
