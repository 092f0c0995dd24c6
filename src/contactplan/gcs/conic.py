"""A sparse conic program and its solution by the ``clarabel`` wheel.

    minimize qᵀx   subject to   A x + s = b,   s ∈ K = K₁ × … × K_p,

with cones in this order: one zero cone (equalities), one nonnegative orthant, then
second-order cones {(t, u): t ≥ ‖u‖} and PSD cones in Clarabel's svec (upper triangle
column by column, off-diagonal entries times √2, so that ⟨svec X, svec Y⟩ = tr XY).
Its dual is: maximize −bᵀz subject to Aᵀz + q = 0, z ∈ K* = K (every cone here is
self-dual). :func:`project_dual` maps any z onto K*, which is what makes a dual bound
from an inexact z valid (:mod:`~contactplan.gcs.certificate`).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from contactplan.relax.solvers import CLARABEL_STATUS, SolveStatus


@dataclass(frozen=True)
class ConicProgram:
    """Data of the program in the module docstring.

    Attributes:
        q, A, b: objective, constraint matrix (CSC) and right-hand side.
        cones: (kind, size) in row order, kind ``"zero"``, ``"nonneg"``, ``"soc"``
            (size = rows) or ``"psd"`` (size = matrix order; rows = size (size + 1) / 2).
    """

    q: np.ndarray
    A: sp.csc_matrix
    b: np.ndarray
    cones: tuple[tuple[str, int], ...]

    @property
    def shape(self) -> tuple[int, int]:
        return self.A.shape


@dataclass(frozen=True)
class ConicSolution:
    """What Clarabel returned.

    Attributes:
        x, s, z: primal iterate, slacks and dual iterate (z the infeasibility
            certificate where ``status`` is infeasible).
        status: :class:`~contactplan.relax.solvers.SolveStatus`.
        solver_status: Clarabel's own word.
        primal_objective, dual_objective: qᵀx and −bᵀz as Clarabel reports them.
        iterations: interior-point iterations.
        solve_time_s: wall-clock time of setup and solve.
    """

    x: np.ndarray
    s: np.ndarray
    z: np.ndarray
    status: SolveStatus
    solver_status: str
    primal_objective: float
    dual_objective: float
    iterations: int
    solve_time_s: float


def rows(kind: str, size: int) -> int:
    """Rows of a cone of ``kind`` and ``size``."""
    return size * (size + 1) // 2 if kind == "psd" else size


def _clarabel_cones(cones):
    import clarabel

    make = {"zero": clarabel.ZeroConeT, "nonneg": clarabel.NonnegativeConeT, "soc": clarabel.SecondOrderConeT, "psd": clarabel.PSDTriangleConeT}
    return [make[kind](size) for kind, size in cones if size > 0]


def solve(
    program: ConicProgram,
    tolerance: float,
    max_iter: int = 200,
    settings: dict | None = None,
    feasibility: float | None = None,
    stop: Callable[[object], bool] | None = None,
) -> ConicSolution:
    """Solve ``program`` with the ``clarabel`` wheel at ``tolerance`` (relative gap) and
    ``feasibility`` (absolute gap and residuals; default ``tolerance``). ``stop``, called
    after every iteration with Clarabel's ``DefaultInfo``, ends the solve early by returning
    True (status ``CUTOFF``, the iterate as it stands).

    ``settings``: further Clarabel settings by name (e.g. ``{"iterative_refinement_enable":
    False}``). The wheel releases the GIL while it solves, so threads solve in parallel.
    A panic inside Clarabel surfaces as a Python exception and is reported as
    ``NUMERICAL_ERROR`` instead of ending the process.
    """
    import clarabel

    options = clarabel.DefaultSettings()
    options.verbose = False
    options.max_iter = int(max_iter)
    for key in ("tol_gap_rel", "tol_ktratio"):
        setattr(options, key, float(tolerance))
    for key in ("tol_gap_abs", "tol_feas"):
        setattr(options, key, float(tolerance if feasibility is None else feasibility))
    options.tol_infeas_abs = options.tol_infeas_rel = min(1e-8, float(tolerance))
    for key, value in (settings or {}).items():
        setattr(options, key, value)
    n = program.A.shape[1]
    start = time.perf_counter()
    try:
        solver = clarabel.DefaultSolver(sp.csc_matrix((n, n)), program.q, program.A, program.b, _clarabel_cones(program.cones), options)
        if stop is not None:
            solver.set_termination_callback(stop)
        result = solver.solve()
    except BaseException as exc:  # a Rust panic arrives as pyo3's PanicException (a BaseException)
        if isinstance(exc, (KeyboardInterrupt, SystemExit)):
            raise
        m = program.A.shape[0]
        nan = float("nan")
        return ConicSolution(np.full(n, nan), np.full(m, nan), np.full(m, nan), SolveStatus.NUMERICAL_ERROR, f"panic: {exc}", nan, nan, 0, time.perf_counter() - start)
    word = str(result.status).split(".")[-1]
    return ConicSolution(
        np.asarray(result.x),
        np.asarray(result.s),
        np.asarray(result.z),
        CLARABEL_STATUS.get(word, SolveStatus.NUMERICAL_ERROR),
        word,
        float(result.obj_val),
        float(result.obj_val_dual),
        int(result.iterations),
        time.perf_counter() - start,
    )


def _cone_groups(program: ConicProgram) -> dict[tuple[str, int], np.ndarray]:
    """{(kind, size): row indices of every cone of that kind and size, one cone a row}."""
    starts: dict[tuple[str, int], list[int]] = {}
    row = 0
    for kind, size in program.cones:
        k = rows(kind, size)
        if kind in ("soc", "psd") and k:
            starts.setdefault((kind, size), []).append(row)
        row += k
    return {key: np.asarray(first)[:, None] + np.arange(rows(*key)) for key, first in starts.items()}


def project_dual(program: ConicProgram, z: np.ndarray) -> np.ndarray:
    """The Euclidean projection of ``z`` onto K* (free on the zero cone, clipped on the
    orthant, the nearest point of each second-order cone, PSD blocks with their negative
    eigenvalues set to zero); cones of one kind and size are projected together."""
    out = np.array(z, dtype=float)
    row = 0
    for kind, size in program.cones:
        if kind == "nonneg":
            np.maximum(out[row : row + size], 0.0, out=out[row : row + size])
        row += rows(kind, size)
    for (kind, size), index in _cone_groups(program).items():
        block = out[index]
        if kind == "soc":
            t, norm = block[:, 0], np.linalg.norm(block[:, 1:], axis=1)
            outside = norm > t
            zero = outside & (norm <= -t)
            scale = 0.5 * (t + norm)
            with np.errstate(invalid="ignore", divide="ignore"):
                ratio = np.where(norm > 0, scale / norm, 0.0)
            move = outside & ~zero
            block[move, 0] = scale[move]
            block[move, 1:] *= ratio[move, None]
            block[zero] = 0.0
        else:
            j, i = np.nonzero(np.tril(np.ones((size, size), dtype=bool)))
            weight = np.where(i == j, 1.0, 1.0 / np.sqrt(2.0))
            X = np.zeros((len(block), size, size))
            X[:, i, j] = block * weight
            X[:, j, i] = block * weight
            w, V = np.linalg.eigh(X)
            negative = w[:, 0] < 0
            if np.any(negative):
                P = (V[negative] * np.maximum(w[negative], 0.0)[:, None, :]) @ np.swapaxes(V[negative], 1, 2)
                block[negative] = P[:, i, j] / weight
        out[index] = block
    return out
