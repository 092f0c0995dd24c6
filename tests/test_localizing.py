"""Localizing matrices of a bounded variable (contactplan.relax.localizing)."""

import dataclasses
import math

import numpy as np
import pytest

from contactplan.errors import InputError
from contactplan.pushing.geometry import standard_slider
from contactplan.pushing.graph import face_modes
from contactplan.pushing.problem import PushingProblem
from contactplan.relax.localizing import localize_bounded
from contactplan.relax.relaxation import relax


def _one_push():
    """One push of the box on face 0 with both end poses fixed: a turn of 0.93 rad over
    1.5 ρ, where the degree-2 relaxation is 17 % below the optimum."""
    from pydrake.solvers import MathematicalProgram

    mode = face_modes(PushingProblem(standard_slider("box"), [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]))[0]
    theta = 0.929
    mode = dataclasses.replace(
        mode, first_pose=(0.0, 0.0, 1.0, 0.0), last_pose=(-1.504, -0.045, math.cos(theta), math.sin(theta))
    )
    prog = MathematicalProgram()
    variables = mode.add_to(prog, redundant=True)
    return mode, prog, variables


def _solve(program):
    from pydrake.solvers import ClarabelSolver

    result = ClarabelSolver().Solve(program)
    assert result.is_success()
    return result


def test_localizing_the_contact_point_closes_the_gap_of_one_push():
    from pydrake.solvers import SnoptSolver

    mode, prog, v = _one_push()
    plain = _solve(relax(prog, mode.groups(v)).program).get_optimal_cost()
    relaxation = relax(prog, mode.groups(v))
    assert localize_bounded(relaxation, v.a, *mode.contact_range) == 2
    localized = _solve(relaxation.program)
    # A feasible point of the QCQP from the localized relaxation's first moments.
    nlp = SnoptSolver().Solve(prog, localized.GetSolution(prog.decision_variables()))
    assert nlp.is_success()
    x = nlp.GetSolution(prog.decision_variables())
    assert prog.CheckSatisfied(prog.GetAllConstraints(), x, 1e-5)
    optimum = nlp.get_optimal_cost()
    assert plain <= 0.85 * optimum  # 5.10 against 6.19 when written
    assert optimum * (1 - 5e-3) <= localized.get_optimal_cost() <= optimum + 1e-6  # 6.184


def test_localized_blocks_replace_their_moment_block_by_two():
    mode, prog, v = _one_push()
    relaxation = relax(prog, mode.groups(v))
    before = relaxation.num_psd_blocks
    holding = [X for X in relaxation.moment_blocks if v.a.get_id() in {u.get_id() for u in X[-1, :-1]}]
    localize_bounded(relaxation, v.a, *mode.contact_range)
    assert relaxation.num_psd_blocks == before + len(holding)
    # The degree-3 moments E[a y_i y_j] are shared by the blocks that hold y_i and y_j.
    shared = {u.get_id() for u in holding[0][-1, :-1]} & {u.get_id() for u in holding[1][-1, :-1]}
    assert len(shared) >= 5  # the middle knot's pose and a


def test_localizing_a_variable_outside_every_block_changes_nothing():
    mode, prog, v = _one_push()
    relaxation = relax(prog, mode.groups(v))
    stranger = prog.NewContinuousVariables(1, "stranger")[0]
    assert localize_bounded(relaxation, stranger, 0.0, 1.0) == 0


@pytest.mark.parametrize("bounds", [(1.0, 1.0), (0.0, np.inf), (np.nan, 1.0), (2.0, 1.0)])
def test_localizing_needs_finite_increasing_bounds(bounds):
    mode, prog, v = _one_push()
    with pytest.raises(InputError, match="finite bounds"):
        localize_bounded(relax(prog, mode.groups(v)), v.a, *bounds)
