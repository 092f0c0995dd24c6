"""The 1-D box-pushing problem (horizon 10): known optimum and tightness of every variant.

The reference optimum is computed independently of the planner: for every contact
pattern "box static, then pushed (sliding) over knots a … b, then static again" the
remaining problem is a small convex QP, solved with scipy; the optimum is the best one.
"""

import math

import numpy as np
import pytest
from scipy.optimize import minimize

from contactplan.implicit import PlannerOptions, check_plan, make_task, plan, plan_to_dict
from contactplan.relax import RelaxationOptions


def _reference_optimum(task) -> float:
    """min over push windows [a, b] of the pattern's QP (non-dimensional units).

    Decision vector z = (f_1 … f_n, x_a … x_{b-1}); finger f_k and box x_k are affine in z:
    the box rests at x_0 before a, slides over knots a … b (finger on its left face,
    f = x − w/2) and rests at the target from b on, with the finger behind it.
    """
    box, finger = task.bodies[0], task.fingers[0]
    table = next(c for c in task.contacts if c.name.endswith("/table"))
    L, costs, mu = task.length_scale, task.costs, table.friction
    n = task.horizon - 1
    half, x0, f0 = 0.5 * box.width / L, box.pose[0] / L, finger.position[0] / L
    xT = task.body_targets[0].x / L
    f_step, x_step = finger.max_step / L, task.max_body_step / L
    static_force = costs.force * task.horizon  # the table carries the weight (1) at every knot
    diff = np.eye(n + 1)[1:] - np.eye(n + 1)[:-1]
    best = math.inf
    for a in range(1, n + 1):
        for b in range(a, n + 1):
            m = n + (b - a)
            F = np.zeros((n + 1, m)); F[1:, :n] = np.eye(n)
            f_c = np.zeros(n + 1); f_c[0] = f0
            X = np.zeros((n + 1, m)); X[a:b, n:] = np.eye(b - a)
            x_c = np.where(np.arange(n + 1) < a, x0, 0.0) + np.where(np.arange(n + 1) >= b, xT, 0.0)
            sliding = np.zeros(n); sliding[a - 1:b] = 1.0
            # cost = w_f |D f|² + Σ_k (w_b + w_γ [k sliding]) (D x)_k²
            W = np.diag(costs.body_motion + costs.slack * sliding)
            DF, DX = diff @ F, diff @ X
            df_c, dx_c = diff @ f_c, diff @ x_c
            H = 2 * (costs.finger_motion * DF.T @ DF + DX.T @ W @ DX)
            g = 2 * (costs.finger_motion * DF.T @ df_c + DX.T @ W @ dx_c)
            c = costs.finger_motion * df_c @ df_c + dx_c @ W @ dx_c
            contact = np.arange(a, b + 1)
            A_eq = F[contact] - X[contact]
            b_eq = -(f_c[contact] - x_c[contact] + half)
            free = np.setdiff1d(np.arange(n + 1), contact)
            A_in = np.vstack([X[free] - F[free], DX[a - 1:b], -DF, DF, -DX, DX])
            b_in = np.concatenate([x_c[free] - half - f_c[free], dx_c[a - 1:b],
                                   f_step - df_c, f_step + df_c, x_step - dx_c, x_step + dx_c])
            res = minimize(lambda z: 0.5 * z @ H @ z + g @ z, np.zeros(m), jac=lambda z: H @ z + g,
                           method="SLSQP", options={"ftol": 1e-14, "maxiter": 500}, constraints=[
                               {"type": "eq", "fun": lambda z: A_eq @ z - b_eq, "jac": lambda z: A_eq},
                               {"type": "ineq", "fun": lambda z: A_in @ z + b_in, "jac": lambda z: A_in}])
            feasible = np.all(A_in @ res.x + b_in > -1e-8) and np.all(np.abs(A_eq @ res.x - b_eq) < 1e-8)
            if res.success and feasible:
                pushing_force = costs.force * (b - a + 1) * 2 * mu ** 2  # finger and table friction = μ
                best = min(best, res.fun + c + static_force + pushing_force)
    return best


@pytest.fixture(scope="module")
def task():
    return make_task("push-1d")


@pytest.fixture(scope="module")
def optimum(task):
    return _reference_optimum(task)


@pytest.fixture(scope="module")
def results(task):
    return {v: plan(task, PlannerOptions(relaxation=RelaxationOptions(variant=v))) for v in ("shor", "eq", "rlt")}


def test_reference_optimum_value(task, optimum):
    assert task.horizon == 10
    assert optimum == pytest.approx(0.8928994, rel=1e-5)


def test_rlt_relaxation_is_tight(results, optimum):
    rlt = results["rlt"]
    assert abs(rlt.gap) < 1e-3
    assert rlt.lower_bound == pytest.approx(optimum, rel=1e-3)
    assert rlt.cost == pytest.approx(optimum, rel=1e-5)
    assert rlt.tightness.rank_one
    assert all(r < 1e-4 for r in rlt.tightness.eigenvalue_ratios)
    assert len(rlt.tightness.eigenvalue_ratios) == rlt.problem_size["psd_blocks"] == 10
    assert rlt.tightness.violations["complementarity"] < 1e-4


def test_weaker_variants_are_looser(results, optimum):
    shor, eq, rlt = results["shor"], results["eq"], results["rlt"]
    assert shor.lower_bound <= eq.lower_bound + 1e-6 <= rlt.lower_bound + 2e-6
    assert shor.lower_bound < 0.5 * optimum      # measured 0.3825
    assert eq.lower_bound < 0.7 * optimum        # measured 0.5564
    for weak in (shor, eq):
        assert weak.tightness.max_eigenvalue_ratio > 1e-2
        assert weak.tightness.violations["complementarity"] > 1e-2
        assert weak.cost >= optimum * (1 - 1e-6)


def test_plan_modes_and_checker(results):
    rlt = results["rlt"]
    finger = rlt.modes["finger/box:left"]
    table = rlt.modes["box:bottom/table"]
    assert finger[0] == "non-contact" and finger[-1] != "non-contact"
    assert table[0] == "sticking" and "sliding right" in table and "sliding left" not in table
    assert check_plan(plan_to_dict(rlt)) == []


def test_fixed_pattern_rounding_reaches_the_optimum(task, optimum):
    result = plan(task, PlannerOptions(rounding="pattern"))
    assert result.cost == pytest.approx(optimum, rel=1e-5)
    assert check_plan(plan_to_dict(result)) == []


def test_dense_and_band_agree_on_a_short_horizon():
    task = make_task("push-1d", horizon=5)
    band = plan(task, PlannerOptions(relaxation=RelaxationOptions("rlt", "band")))
    dense = plan(task, PlannerOptions(relaxation=RelaxationOptions("rlt", "dense")))
    assert dense.problem_size["psd_blocks"] == 1
    assert band.lower_bound <= dense.lower_bound + 1e-5 <= dense.cost + 2e-5
    assert dense.gap < 1e-3 and band.gap < 1e-3
