"""The QCQP -> SDP layer on problems with known optima."""

import numpy as np
import pytest
from pydrake.solvers import MathematicalProgram, QuadraticConstraint

from contactplan.errors import InputError
from contactplan.relax import RelaxationOptions, moment_eigenvalue_ratios, quadratic_equality_violations, relax, solve_convex


def bilinear_box():
    """max x·y s.t. x + y ≤ 1.5, 0 ≤ x, y ≤ 1: optimum −0.5625 at x = y = 0.75."""
    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(2, "x")
    prog.AddBoundingBoxConstraint(0, 1, x)
    prog.AddLinearConstraint(x[0] + x[1] <= 1.5)
    prog.AddQuadraticCost(-x[0] * x[1], is_convex=False)
    return prog, x


def test_products_make_the_relaxation_exact():
    prog, x = bilinear_box()
    rel = relax(prog, options=RelaxationOptions(variant="rlt", sparsity="dense"))
    result = solve_convex(rel.program)
    assert result.get_optimal_cost() == pytest.approx(-0.5625, abs=1e-6)
    assert np.allclose(result.GetSolution(x), [0.75, 0.75], atol=1e-4)
    assert moment_eigenvalue_ratios(result, rel.moment_blocks)[0] < 1e-6


def test_shor_alone_is_unbounded_on_the_same_problem():
    from contactplan.errors import InfeasibleProblemError, SolverError

    prog, _ = bilinear_box()
    rel = relax(prog, options=RelaxationOptions(variant="shor", sparsity="dense"))
    with pytest.raises((SolverError, InfeasibleProblemError)):
        solve_convex(rel.program)


def circle_chain(n):
    """min Σ (x_k − t_k)² over points on the unit circle, x_{k+1}·x_k ≥ cos 0.3.

    Targets t_k on the circle itself with small steps: the optimum is 0 at x_k = t_k.
    """
    prog = MathematicalProgram()
    pts = prog.NewContinuousVariables(n, 2, "p")
    angles = 0.2 * np.arange(n)
    for k in range(n):
        prog.AddBoundingBoxConstraint(-1, 1, pts[k])
        prog.AddQuadraticConstraint(pts[k, 0] ** 2 + pts[k, 1] ** 2, 1, 1, QuadraticConstraint.HessianType.kIndefinite).evaluator().set_description("so2")
        t = np.array([np.cos(angles[k]), np.sin(angles[k])])
        prog.AddQuadraticCost((pts[k, 0] - t[0]) ** 2 + (pts[k, 1] - t[1]) ** 2, is_convex=True)
    for k in range(n - 1):
        prog.AddQuadraticConstraint(pts[k, 0] * pts[k + 1, 0] + pts[k, 1] * pts[k + 1, 1], np.cos(0.3), np.inf, QuadraticConstraint.HessianType.kIndefinite)
    return prog, pts, angles


def test_band_relaxation_has_one_block_per_knot_pair_and_reads_back():
    prog, pts, angles = circle_chain(6)
    groups = [[*pts[k], *pts[k + 1]] for k in range(5)]
    band = relax(prog, groups, RelaxationOptions(sparsity="band"))
    dense = relax(prog, groups, RelaxationOptions(sparsity="dense"))
    assert band.num_psd_blocks == 5 and dense.num_psd_blocks == 1
    rb, rd = solve_convex(band.program), solve_convex(dense.program)
    assert rb.get_optimal_cost() <= rd.get_optimal_cost() + 1e-6
    assert rd.get_optimal_cost() == pytest.approx(0.0, abs=1e-5)
    read = rb.GetSolution(pts)
    assert np.allclose(read, np.c_[np.cos(angles), np.sin(angles)], atol=1e-3)
    worst = quadratic_equality_violations(prog, rb.GetSolution)
    assert set(worst) == {"so2"} and worst["so2"] < 1e-4


def test_bad_options_are_named():
    with pytest.raises(InputError, match="variant must be one of"):
        RelaxationOptions(variant="sos")
    with pytest.raises(InputError, match="sparsity"):
        RelaxationOptions(sparsity="chordal")


def test_solver_choice_sets_an_option_without_losing_the_others():
    from contactplan.relax import SolverChoice

    base = SolverChoice(extra_options=(("static_regularization_constant", 1e-7), ("iterative_refinement_enable", 0)))
    refined = base.with_option("iterative_refinement_enable", 1)
    assert dict(refined.extra_options) == {"static_regularization_constant": 1e-7, "iterative_refinement_enable": 1}
    assert refined.sets("iterative_refinement_enable") and not SolverChoice().sets("iterative_refinement_enable")
    assert base.extra_options[1] == ("iterative_refinement_enable", 0)  # frozen: the original is unchanged


def test_second_moment_points_at_the_product_in_a_block():
    """min X_xx + 4 X_yy s.t. x·y = 1: the moments at the optimum are X_xx = 2, X_yy = ½, X_xy = 1."""
    prog = MathematicalProgram()
    x, y, z = prog.NewContinuousVariables(3, "v")
    prog.AddBoundingBoxConstraint(0, 4, [x, y, z])
    prog.AddQuadraticConstraint(x * y, 1, 1, QuadraticConstraint.HessianType.kIndefinite)
    prog.AddQuadraticCost(x * x + 4 * y * y, is_convex=False)  # lifted: a cost on the moments
    prog.AddLinearCost(z)
    rel = relax(prog, [[x, y], [z]], RelaxationOptions(variant="shor", sparsity="band"))
    result = solve_convex(rel.program)
    assert result.get_optimal_cost() == pytest.approx(4.0, abs=1e-5)
    values = {pair: result.GetSolution(rel.second_moment(*pair)) for pair in ((x, x), (y, y), (x, y), (y, x))}
    assert values[(x, x)] == pytest.approx(2.0, abs=1e-4) and values[(y, y)] == pytest.approx(0.5, abs=1e-4)
    assert values[(x, y)] == pytest.approx(1.0, abs=1e-5) and values[(y, x)] == values[(x, y)]
    with pytest.raises(InputError, match="no moment block holds both"):
        rel.second_moment(x, z)
