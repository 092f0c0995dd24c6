"""End-to-end pushing plans, verified by the independent checker."""

import json
import math

import numpy as np
import pytest

from contactplan.cli import main
from contactplan.errors import InputError, SolverError
from contactplan.pushing.checker import check_plan, check_plan_file
from contactplan.pushing.config import (
    BuildOptions,
    CertifyOptions,
    ModelOptions,
    PushingConfig,
    RefineOptions,
    RoundOptions,
)
from contactplan.pushing.geometry import standard_slider
from contactplan.pushing.plan import Plan
from contactplan.pushing.planner import PushingPlanner
from contactplan.pushing.problem import PushingProblem

BOX_START = [-0.15, 0.05, 1.2]


def config(max_contacts=None, integration="euler", threads=2, build=None, round=None, refine=None, certify=None) -> PushingConfig:
    """A configuration with the given stage options (dicts of fields; defaults elsewhere)."""
    return PushingConfig(
        model=ModelOptions(max_contacts=max_contacts, integration=integration),
        threads=threads,
        build=BuildOptions(**(build or {})),
        round=RoundOptions(**(round or {})),
        refine=RefineOptions(**(refine or {})),
        certify=CertifyOptions(**(certify or {})),
    )


@pytest.fixture(scope="module")
def box_plan():
    return PushingPlanner().plan(PushingProblem(standard_slider("box"), BOX_START, [0, 0, 0]))


def test_box_plan_passes_the_checker(box_plan):
    assert check_plan(box_plan.document) == []
    knots = box_plan.knots
    assert np.allclose(knots[0]["slider"], BOX_START) and np.allclose(knots[0]["pusher"], [-0.3, 0])
    assert np.allclose(knots[-1]["slider"][:2], 0, atol=1e-9)
    assert math.isclose(math.remainder(knots[-1]["slider"][2], 2 * math.pi), 0, abs_tol=1e-9)
    assert any(m.startswith("face_") for m in box_plan.modes)
    assert any(np.linalg.norm(k["force"]) > 0 for k in knots)


def test_bounds_are_ordered_and_the_gap_is_a_fraction(box_plan):
    lb, restriction, cost = box_plan.lower_bound, box_plan.stats["restriction_cost"], box_plan.cost
    # The restriction is the plain SDP's on the path, the bound may be a localized branch's.
    assert 0 < lb <= cost + 1e-6 and restriction <= cost + 2e-6
    assert box_plan.gap == pytest.approx((cost - lb) / lb)
    times = box_plan.stats["times"]
    assert times["total"] >= times["build"] + times["relax"] + times["round"] + times["refine"] + times["certify"] - 1e-6
    assert box_plan.times.total == pytest.approx(times["total"])
    tight = box_plan.stats["tightness"]
    assert set(tight["equality_violation"]) >= {"so2", "dynamics", "torque"}
    assert all(0 <= r <= 1 for r in tight["eigenvalue_ratios"])


def test_the_plan_states_its_certificate(box_plan):
    from contactplan.pushing.certificate_terms import BoundKind
    from contactplan.pushing.result import PlanStatus

    certificate = box_plan.document["certificate"]
    problem = certificate["problem_class"]
    assert problem["max_contacts"] == 3 and problem["knots_per_contact"] == 3 and problem["contact_margin_m"] == 0.015
    assert problem["route_slack"] == 1 and problem["integration"] == "euler" and problem["friction"] == {"table": 0.5, "pusher": 0.1}
    assert problem["max_step_rotation_rad"] == pytest.approx(math.pi / 3) and problem["cost_weights"]["contact_cost"] == 1.0
    contacts = sum(m.startswith("face_") for m in box_plan.modes)
    assert certificate["contacts"] == contacts and certificate["constant_cost"] == pytest.approx(contacts)
    lb, cost = box_plan.lower_bound, box_plan.cost
    assert box_plan.gap_variable == pytest.approx((cost - lb) / (lb - contacts)) and box_plan.gap_variable > box_plan.gap
    assert certificate["bound_kind"] == box_plan.bound_kind.value and box_plan.bound_kind in tuple(BoundKind)
    assert set(certificate["solver_statuses"]) == {"relaxation", "restriction", "nlp"}
    assert sum(certificate["solver_statuses"]["relaxation"].values()) == len(box_plan.stats["branch_bounds"])
    # The bound is flagged exactly where it is not valid at any tolerance, or a solve was inexact.
    assert (box_plan.status is PlanStatus.SOLVED) == (not certificate["flags"]) and box_plan.document["status"] == box_plan.status.value
    assert box_plan.bound_kind.rigorous or any("tolerance" in flag for flag in certificate["flags"])
    assert box_plan.candidates and box_plan.size.branches == 16 and box_plan.stats["problem_size"]["psd_blocks"] == box_plan.size.psd_blocks


def test_plan_files_round_trip_and_check(tmp_path, box_plan):
    path = box_plan.save(tmp_path / "plan.json")
    again = Plan.load(path)
    assert again.cost == box_plan.cost and again.modes == box_plan.modes
    assert check_plan_file(path) == []
    assert main(["check", str(path)]) == 0
    original = json.loads(path.read_text())
    doc = json.loads(path.read_text())
    doc["knots"][3]["slider"][0] += 0.05  # teleport the slider
    path.write_text(json.dumps(doc))
    assert main(["check", str(path)]) == 1
    # An edited cost, bound or gap disagrees with the knots, the weights or the other claims.
    for key, edit in (("cost", 0.99), ("lower_bound", 1.01), ("gap", 0.5)):
        doc = dict(original, **{key: original[key] * edit})
        path.write_text(json.dumps(doc))
        assert main(["check", str(path)]) == 1, key
        assert {v.check for v in check_plan(doc)} <= {"cost", "gap", "bound"}
    doc = json.loads(json.dumps(original))
    doc["certificate"]["gap_variable"] *= 1.1
    assert {v.check for v in check_plan(doc)} == {"gap"}
    doc = json.loads(json.dumps(original))
    doc["certificate"]["problem_class"]["cost_weights"]["w_force"] = 2.0  # weights other than the plan's
    assert {v.check for v in check_plan(doc)} == {"cost"}


def test_dense_relaxation_bounds_at_least_as_high():
    from contactplan.pushing.build import build_tree
    from contactplan.pushing.graph import SOURCE, TARGET
    from contactplan.gcs.shortest_path import solve_relaxation
    from contactplan.relax import RelaxationOptions, SolverChoice

    bounds = {}
    for sparsity in ("band", "dense"):
        cfg = PushingConfig(build=BuildOptions(relaxation=RelaxationOptions(sparsity=sparsity)))
        problem = PushingProblem(standard_slider("triangle"), [-0.1, 0.05, 0.5], [0, 0, 0], config=cfg)
        graph = build_tree(problem).graph.graph
        bounds[sparsity] = solve_relaxation(graph, SOURCE, TARGET, SolverChoice()).lower_bound
    # Equal here to the solver's relative tolerance (1e-6 each; 15.677481 against 15.677459 once).
    assert bounds["band"] <= bounds["dense"] * (1 + 1e-5)


def test_tee_plans_and_passes_the_checker():
    plan = PushingPlanner().plan(PushingProblem(standard_slider("tee"), [0.1, 0.1, 1.0], [0, 0, 0]))
    assert check_plan(plan.document) == []
    assert plan.gap >= -1e-6
    assert plan.document["slider"]["name"] == "tee" and len(plan.document["slider"]["parts"]) == 2


def test_improvement_round_finds_a_cheaper_plan_under_the_same_bound():
    # Public instance 75 (convex_4, 4.9 cm from the goal, turned 25°), the tree relaxed as
    # one graph: the first sampled paths round at 88 % above the bound; without their last
    # contacts the relaxation moves to a contact sequence that rounds 19 % cheaper. (Its
    # branches find that plan in the first round.)
    start = [0.046302, -0.015352, 0.442645]
    plans = {
        rounds: PushingPlanner().plan(
            PushingProblem(standard_slider("convex_4"), start, [0, 0, 0], config=config(round={"improvement_rounds": rounds}, build={"branch_depth": 0}))
        )
        for rounds in (0, 1)
    }
    assert plans[0].stats["improvement_rounds"] == 0 and plans[1].stats["improvement_rounds"] == 1
    assert plans[1].lower_bound == pytest.approx(plans[0].lower_bound, rel=1e-6)
    assert plans[1].cost < 0.9 * plans[0].cost
    assert check_plan(plans[1].document) == []


def test_trapezoidal_integration_plans_pass_the_checker():
    plan = PushingPlanner().plan(PushingProblem(standard_slider("box"), BOX_START, [0, 0, 0], config=config(integration="trapezoidal")))
    assert plan.document["integration"] == "trapezoidal" and plan.document["certificate"]["problem_class"]["integration"] == "trapezoidal"
    assert check_plan(plan.document) == []  # the cost too, recomputed with the trapezoidal rule
    assert plan.lower_bound <= plan.cost * (1 + 1e-5)
    with pytest.raises(InputError, match="ModelOptions.integration must be one of 'euler', 'trapezoidal'"):
        ModelOptions(integration="rk4")


def test_config_rejects_no_thread_and_a_negative_branch_depth():
    with pytest.raises(InputError, match="PushingConfig.threads must be an integer ≥ 1"):
        PushingConfig(threads=0)
    with pytest.raises(InputError, match="BuildOptions.branch_depth must be an integer ≥ 0"):
        BuildOptions(branch_depth=-1)


def test_config_rejects_a_negative_improvement_gap():
    with pytest.raises(InputError, match="RoundOptions.improvement_gap must be a non-negative finite number"):
        RoundOptions(improvement_gap=-0.1)
    with pytest.raises(InputError, match="RefineOptions.gap must be None or a non-negative finite number"):
        RefineOptions(gap=math.nan)
    with pytest.raises(InputError, match="RoundOptions.nlp_solver must be one of 'snopt', 'ipopt'"):
        RoundOptions(nlp_solver="knitro")


@pytest.mark.parametrize("localize", ["contact_point", "normal_force", None])
def test_config_rejects_unknown_localizing(localize):
    with pytest.raises(InputError, match="BuildOptions.localize must be one of 'lazily', 'all', 'none'"):
        BuildOptions(localize=localize)


@pytest.mark.parametrize(
    "start, pusher, message",
    [
        ([-0.2, 0.0, 0.0], [-0.3, 0.0], "overlaps the slider"),
        ([0.35, 0.0, 0.0], [-0.3, 0.0], "outside the 0.6 m workspace"),
        ([float("nan"), 0.0, 0.0], [-0.3, 0.0], "contains NaN"),
        ([0.0, 0.0, 0.0], [-0.4, 0.0], "outside the workspace"),
    ],
)
def test_bad_problems_are_rejected_before_solving(start, pusher, message):
    with pytest.raises(InputError, match=message):
        PushingProblem(standard_slider("box"), start, [0, 0, 0], pusher)


def test_cli_push_writes_plan_figure_and_animation(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["push", "--slider", "triangle", "--start", "-0.1,0.05,0.3", "--out", str(out)]) == 0
    for name in ("plan.json", "plan.png", "plan.gif"):
        assert (out / name).stat().st_size > 1000
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["cost"] * (1 + 1e-5) >= summary["lower_bound"]  # the bound can be exact
    assert check_plan_file(out / "plan.json") == []


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--slider", "hexagon", "--start", "0,0,0"], "unknown slider 'hexagon'"),
        (["--slider", "box", "--start", "0,0"], "--start must be 3"),
        (["--slider", "box", "--start", "nan,0,0"], "NaN"),
        (["--slider", "box", "--start", "-0.2,0,0"], "overlaps"),
        (["--slider", "box"], "--start X,Y,THETA is required"),
        (["--slider", "box", "--start", "0.1,0,0", "--max-contacts", "0"], "max_contacts must be an integer ≥ 1"),
        (["--slider", "box", "--start", "0.1,0,0", "--path-bound", "-1"], "path_bound_max_paths must be an integer ≥ 0"),
    ],
)
def test_cli_bad_input_exits_2_with_one_line(tmp_path, capsys, argv, message):
    assert main(["push", *argv, "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1


def test_cli_non_convex_vertices_file(tmp_path, capsys):
    path = tmp_path / "l.json"
    path.write_text(json.dumps({"vertices": [[0, 0], [0.2, 0], [0.2, 0.1], [0.1, 0.1], [0.1, 0.2], [0, 0.2]]}))
    assert main(["push", "--vertices", str(path), "--start", "0,0,0", "--out", str(tmp_path)]) == 2
    assert "not convex" in capsys.readouterr().err


def test_batch_keeps_going_and_reports_failures(tmp_path):
    from contactplan import batch

    instances = {
        "sliders": {"blob": [[0, 0], [1, 0], [0.5, 0.2], [1, 1], [0, 1]]},
        "instances": [
            {"slider": "blob", "start": [0, 0, 0]},
            {"slider": "box", "start": [-0.12, 0.0, 0.0]},
            {"slider": "nosuch", "start": [0, 0, 0]},
        ],
    }
    path = tmp_path / "instances.json"
    path.write_text(json.dumps(instances))
    entries = batch.run_batch(path, tmp_path / "out", workers=1, media=False)
    assert [e["success"] for e in entries] == [False, True, False]
    assert "not convex" in entries[0]["error"] and entries[0]["status"] == "bad_input"
    assert "unknown slider 'nosuch'" in entries[2]["error"]
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary[1]["plan"] and check_plan_file(tmp_path / "out" / summary[1]["plan"]) == []
    assert set(summary[1]) >= {"slider", "start", "goal", "success", "lower_bound", "cost", "gap", "times", "plan", "error"}
    assert set(summary[1]["times"]) == {"build", "relax", "round", "refine", "certify", "total"}


def test_solver_failure_is_reported_not_raised(monkeypatch):
    from contactplan import batch, isolation

    def failing(problem, *args, **kwargs):
        raise SolverError("clarabel failed on the GCS relaxation with status NumericalError", "clarabel", "NumericalError")

    monkeypatch.setattr(isolation, "run_planner", failing)  # the batch plans in a child interpreter
    inst = batch.Instance(0, "box", [-0.12, 0, 0], [0, 0, 0], [-0.3, 0], [-0.3, 0])
    entry = batch.plan_instance(inst, None, batch.PushingConfig(), None, False)
    assert not entry["success"] and entry["status"] == "NumericalError" and "clarabel" in entry["error"]
    assert entry["plan"] is None


TRIANGLE = [-0.1, 0.05, 0.5]


def _triangle(**options) -> PushingProblem:
    return PushingProblem(standard_slider("triangle"), TRIANGLE, [0, 0, 0], config=config(**options))


def _failing(*args, **kwargs):
    raise SolverError("clarabel failed on the GCS relaxation with status NumericalError", "clarabel", "NumericalError")


def test_branch_relaxation_bounds_the_plan_and_falls_back_to_the_whole_graph(monkeypatch):
    import contactplan.pushing.bounds as relaxing

    problem = _triangle(max_contacts=2)
    plan = PushingPlanner().plan(problem)
    branch_bounds = plan.stats["branch_bounds"]
    # Depth 2 on 3 faces and 2 contacts: "f" (one contact) and "f-g..." (two).
    assert len(branch_bounds) == 3 + 6 and plan.lower_bound == pytest.approx(min(branch_bounds.values()), rel=1e-12)
    faces = [m.split("_")[1] for m in plan.modes if m.startswith("face_")]
    label = faces[0] if len(faces) == 1 else f"{faces[0]}-{faces[1]}..."
    assert branch_bounds[label] <= plan.cost * (1 + 1e-5)  # localized (K = 2), the bound can be exact
    assert check_plan(plan.document) == []
    whole = PushingPlanner().plan(_triangle(max_contacts=2, build={"branch_depth": 0}))
    assert whole.stats["branch_bounds"] == {}
    assert whole.lower_bound * (1 - 1e-5) <= plan.lower_bound <= plan.cost * (1 + 1e-5)

    monkeypatch.setattr(relaxing, "solve_relaxations", _failing)
    fallback = PushingPlanner().plan(problem)
    assert fallback.stats["branch_bounds"] == {} and fallback.lower_bound == pytest.approx(whole.lower_bound, rel=1e-6)


def test_lazy_localizing_gives_the_bound_of_localizing_every_branch(monkeypatch):
    import contactplan.pushing.bounds as bounds

    def plan_with(localize="lazily"):
        return PushingPlanner().plan(_triangle(max_contacts=2, build={"localize": localize}))

    lazy, every, plain = plan_with(), plan_with("all"), plan_with("none")
    assert lazy.lower_bound == pytest.approx(every.lower_bound, rel=1e-5)
    assert lazy.lower_bound >= plain.lower_bound * (1 + 1e-3)  # localizing raises this bound
    assert lazy.stats["localize"]["variables"] == ["contact_point"]
    assert 1 <= len(lazy.stats["localize"]["branches"]) < len(every.stats["localize"]["branches"]) == 9
    assert plain.stats["localize"] == {"variables": [], "branches": []}
    for label, bound in lazy.stats["branch_bounds"].items():
        assert bound <= every.stats["branch_bounds"][label] * (1 + 1e-5)
        if label in lazy.stats["localize"]["branches"]:  # a localized bound only rises
            assert bound >= plain.stats["branch_bounds"][label] * (1 - 1e-5)
        else:  # screened at a looser tolerance: close to the plain bound, and below it where only the primal objective is known
            assert plain.stats["branch_bounds"][label] * (1 - 1e-2) <= bound <= plain.stats["branch_bounds"][label] * (1 + 1e-3)
    assert check_plan(lazy.document) == []

    calls, real = [], bounds.solve_relaxations

    def failing_when_localizing(graphs, *args, **kwargs):
        if calls and not all(any(g is h for h in calls[0]) for g in graphs):
            calls.append(graphs)
            _failing()
        calls.append(graphs)
        return real(graphs, *args, **kwargs)

    monkeypatch.setattr(bounds, "solve_relaxations", failing_when_localizing)
    kept = plan_with()  # the localized branches fail: the screened bounds stay and certify
    assert kept.stats["localize"]["branches"] == [] and len(kept.stats["branch_bounds"]) == 9
    assert plain.lower_bound * (1 - 2e-3) <= kept.lower_bound <= plain.lower_bound * (1 + 1e-3)
    assert check_plan(kept.document) == []


def test_a_branch_infeasible_at_the_screening_tolerance_is_solved_again_before_it_is_dropped(monkeypatch):
    import contactplan.pushing.bounds as bounds

    real, screened = bounds.solve_relaxations, []

    def doubting(graphs, source, target, choice, *args, **kwargs):
        solutions = real(graphs, source, target, choice, *args, **kwargs)
        if choice.tolerance > 1e-6 and not screened:  # the screening: call the least branch infeasible
            k = min((k for k, s in enumerate(solutions) if s is not None), key=lambda k: solutions[k].lower_bound)
            screened.append(graphs[k])
            solutions[k] = None
        return solutions

    honest = PushingPlanner().plan(_triangle(max_contacts=2))
    monkeypatch.setattr(bounds, "solve_relaxations", doubting)
    doubted = PushingPlanner().plan(_triangle(max_contacts=2))
    assert screened and doubted.lower_bound == pytest.approx(honest.lower_bound, rel=1e-5)
    assert all(math.isfinite(b) for b in doubted.stats["branch_bounds"].values()) == all(
        math.isfinite(b) for b in honest.stats["branch_bounds"].values()
    )


def test_an_inexact_relaxation_is_reported_and_flagged_where_it_leaves_the_bound_uncertified(monkeypatch):
    from dataclasses import replace

    import contactplan.pushing.bounds as bounds
    from contactplan.gcs import BoundKind
    from contactplan.pushing.result import PlanStatus

    real = bounds.solve_relaxations

    def inexact(kind):
        def solve(*args, **kwargs):
            return [None if s is None else replace(s, status="inaccurate", bound_kind=kind) for s in real(*args, **kwargs)]

        return solve

    monkeypatch.setattr(bounds, "solve_relaxations", inexact(BoundKind.DUAL))
    dual = PushingPlanner().plan(_triangle(max_contacts=2))  # a dual bound holds whatever the accuracy
    assert dual.document["certificate"]["solver_statuses"]["relaxation"].get("inaccurate")
    assert dual.status is PlanStatus.SOLVED and dual.document["certificate"]["flags"] == [] and check_plan(dual.document) == []
    monkeypatch.setattr(bounds, "solve_relaxations", inexact(BoundKind.PRIMAL))
    primal = PushingPlanner().plan(_triangle(max_contacts=2))  # a primal objective of an inexact solve bounds nothing
    flags = primal.document["certificate"]["flags"]
    assert primal.status is PlanStatus.SOLVED_INACCURATE and primal.bound_kind.value == "primal"
    assert any("inexactly" in flag and "inaccurate" in flag for flag in flags) and any("primal objective" in flag for flag in flags)
    assert check_plan(primal.document) == []


def test_the_kind_of_a_least_bound_is_the_least_trustworthy_of_its_parts():
    from contactplan.pushing.certificate_terms import BoundKind, weakest

    dual, path, primal = BoundKind.DUAL, BoundKind.PATH, BoundKind.PRIMAL
    assert weakest([]) is dual and weakest([dual, dual]) is dual
    assert weakest([path]) is path and weakest([dual, path]) is path
    assert weakest([path, primal, dual]) is primal and weakest(iter([primal])) is primal
    assert [k.rigorous for k in (dual, path, primal)] == [True, False, False]


def test_the_stages_run_one_by_one():
    from contactplan.pushing.bounds import relax
    from contactplan.pushing.build import build
    from contactplan.pushing.certify import certify
    from contactplan.pushing.refine import refine
    from contactplan.pushing.result import StageTimes, plan_result
    from contactplan.pushing.rounding import round_plan

    problem = _triangle(max_contacts=2)
    cfg = problem.config
    built = build(problem, cfg.build)
    assert built.size.branches == 9 and built.size.psd_blocks > 0 and built.size.psd_block_copies >= built.size.psd_blocks
    relaxed = relax(built, cfg.relax, cfg.solver, cfg.threads)
    rounded = round_plan(relaxed, cfg.round, cfg.solver, cfg.threads)
    assert rounded.best is not None and rounded.best.restriction.cost <= rounded.best.cost + 2e-6
    refined = refine(relaxed, rounded, cfg.refine, cfg.round, cfg.solver, cfg.threads)
    certified = certify(refined, cfg.certify, cfg.solver, cfg.threads)
    assert certified.lower_bound == pytest.approx(refined.relaxed.lower_bound)
    assert certified.lower_bound <= refined.rounded.best.cost * (1 + 1e-5)
    result = plan_result(built, refined, certified, StageTimes(built.time_s, relaxed.time_s, rounded.time_s, refined.time_s, certified.time_s, 0.0))
    planned = PushingPlanner().plan(problem)
    assert (result.lower_bound, result.cost, result.modes) == (pytest.approx(planned.lower_bound, rel=1e-9), pytest.approx(planned.cost, rel=1e-9), planned.modes)
    assert check_plan(result.document) == []


def test_refining_a_large_gap_gives_the_split_bound_and_never_a_dearer_plan(monkeypatch):
    import contactplan.pushing.refine as refining
    import contactplan.pushing.rounding as rounding
    from contactplan.pushing.bounds import localize_least, relax
    from contactplan.pushing.build import build

    def problem_with(**refine):
        options = dict(max_contacts=3, round={"num_paths": 2}, refine=refine)
        return PushingProblem(standard_slider("triangle"), [0.08, -0.06, 2.5], [0, 0, 0], config=config(**options))

    plain = PushingPlanner().plan(problem_with(gap=None))
    # The split bound, stage by stage: the branches relaxed, then localized per whole contact sequence.
    cfg = problem_with(gap=None).config
    relaxed = relax(build(problem_with(gap=None), cfg.build), cfg.relax, cfg.solver, cfg.threads)
    by_sequence = localize_least(relaxed, cfg.solver, cfg.threads, split=True)
    split = by_sequence.lower_bound
    least = min(by_sequence.parts, key=lambda p: p.bound)  # a whole sequence: exact, or of max_contacts contacts
    assert least.localized and (least.exact or len(least.prefix) == 3)
    assert split >= relaxed.lower_bound * (1 - 1e-5)
    sweeping, swept = [], []
    real_sample, real_sweep = rounding.sample_paths, refining.sweep

    def recording(graph, source, target, solution, *args):
        if sweeping:
            swept.append(solution.lower_bound)
        return real_sample(graph, source, target, solution, *args)

    def sweep(relaxed, rounded, *args):
        sweeping.append(rounded.best.cost)
        return real_sweep(relaxed, rounded, *args)

    monkeypatch.setattr(rounding, "sample_paths", recording)
    monkeypatch.setattr(refining, "sweep", sweep)
    refined = PushingPlanner().plan(problem_with(gap=0.1, sectors=1))
    assert plain.gap > 0.2 and plain.stats["refined"] == {}
    assert refined.stats["refined"]["bound_before"] == pytest.approx(plain.lower_bound, rel=1e-9)
    assert refined.lower_bound == pytest.approx(split, rel=1e-5) and refined.lower_bound > plain.lower_bound * (1 + 1e-3)
    assert refined.cost <= plain.cost * (1 + 1e-9) and refined.lower_bound <= refined.cost
    assert check_plan(refined.document) == []
    # the sweep drew paths only from the parts whose bound lies below the plan in hand, from each once
    below = [bound for bound in refined.stats["branch_bounds"].values() if bound < sweeping[0]]
    assert sweeping == [pytest.approx(plain.cost, rel=1e-9)] and sorted(swept) == pytest.approx(sorted(below), rel=2e-3)
    assert 1 <= refined.stats["refined"]["swept"] <= len(below) < len(refined.stats["branch_bounds"])
    monkeypatch.undo()
    sectors = PushingPlanner().plan(problem_with(gap=0.1, sectors=2))  # the joints' headings split in two arcs: higher still
    assert refined.lower_bound * (1 + 1e-3) <= sectors.lower_bound <= sectors.cost and check_plan(sectors.document) == []


def test_refine_solves_its_relaxations_with_more_regularization_unless_the_solver_sets_its_own(monkeypatch):
    import contactplan.pushing.refine as refining
    from contactplan.relax.solvers import SolverChoice

    key = "static_regularization_constant"
    assert dict(refining.refine_solver(SolverChoice()).extra_options)[key] == refining.REGULARIZATION > 1e-8
    assert dict(refining.refine_solver(SolverChoice(extra_options=((key, 1e-6),))).extra_options)[key] == 1e-6
    assert refining.refine_solver(SolverChoice(name="scs")).extra_options == ()
    seen = []
    real = refining.localize_least

    def recording(relaxed, solver, *args, **kwargs):
        seen.append(solver)
        return real(relaxed, solver, *args, **kwargs)

    monkeypatch.setattr(refining, "localize_least", recording)
    problem = PushingProblem(standard_slider("triangle"), [0.08, -0.06, 2.5], [0, 0, 0], config=config(max_contacts=3, round={"num_paths": 2}))
    result = PushingPlanner().plan(problem)
    assert result.stats["refined"] and [dict(s.extra_options).get(key) for s in seen] == [refining.REGULARIZATION]
    assert problem.config.solver.extra_options == () and check_plan(result.document) == []


def test_parallel_rounding_gives_the_serial_plan():
    plans = [PushingPlanner().plan(_triangle(threads=n)) for n in (1, 2)]
    assert plans[0].modes == plans[1].modes
    assert plans[0].cost == pytest.approx(plans[1].cost, rel=1e-6)
    # the localizing queue ends at the least localized bound whatever order the solves end in
    assert plans[0].lower_bound == pytest.approx(plans[1].lower_bound, rel=1e-6)
    assert all(check_plan(p.document) == [] for p in plans)


def test_the_relaxations_without_the_tried_contacts_are_solved_lazily_least_bound_first(monkeypatch):
    import contactplan.pushing.rounding as rounding
    from contactplan.pushing.bounds import relax
    from contactplan.pushing.build import build
    from contactplan.pushing.graph import SOURCE, TARGET

    problem = _triangle(max_contacts=2)
    cfg = problem.config
    relaxed = relax(build(problem, cfg.build), cfg.relax, cfg.solver, cfg.threads)
    graphs = relaxed.graph.graphs
    state = rounding._Rounding(relaxed, cfg.round, cfg.solver, cfg.threads)
    least = relaxed.ranked[0]
    state.tried.update(state.drawn(least.graph, least.solution, 2, 0))
    real, solved = rounding.solve_relaxations, []

    def counting(batch, *args, **kwargs):
        solved.extend(batch)
        return real(batch, *args, **kwargs)

    monkeypatch.setattr(rounding, "solve_relaxations", counting)
    try:
        flows = state.exclude_tried("test")
        ranked = [next(flows)]
        first = len(solved)
        ranked += list(flows)
        every = real(graphs, SOURCE, TARGET, cfg.solver, cfg.threads, preprocessing=False)
    finally:
        state.allow_all()
    bounds = [solution.lower_bound for _, solution in ranked]
    # the least bound came out before every graph was solved, and the order is that of solving them all
    assert first < len(graphs) and len(solved) == len(graphs)
    assert all(a <= b * (1 + 1e-6) for a, b in zip(bounds, bounds[1:]))
    assert bounds == pytest.approx(sorted(s.lower_bound for s in every if s is not None), rel=1e-6)
    before = dict(zip(map(id, graphs), relaxed.graph_bounds))  # the branches' bounds as relaxed (screened)
    assert all(s.lower_bound >= before[id(g)] * (1 - 1e-3) for g, s in ranked)  # forbidding edges only raises them


def test_ipopt_never_solves_two_programs_at_once(monkeypatch):
    # MUMPS (IPOPT's linear solver) is not thread-safe: parallel IPOPT solves changed results.
    import contactplan.pushing.polish as polish
    from contactplan.relax.nlp import parallel_threads

    calls = []
    real = polish.solve_many

    def recording(programs, guesses, solver, options, threads=1):
        calls.append((solver, len(programs), parallel_threads(solver, threads)))
        return real(programs, guesses, solver, options, threads)

    monkeypatch.setattr(polish, "solve_many", recording)
    plan = PushingPlanner().plan(_triangle(threads=2, round={"nlp_solver": "ipopt"}))
    assert check_plan(plan.document) == []
    assert any(name == "ipopt" for name, _, _ in calls)
    assert all((n, threads) == (1, 1) for name, n, threads in calls if name == "ipopt")
    assert parallel_threads("snopt", 2) == 2


def test_snopt_resumes_from_its_last_iterate_at_its_iteration_limit(monkeypatch):
    # 10 major iterations are too few for every triangle path: without resumes IPOPT
    # finishes the plan; with them SNOPT does, from its own last iterates, at the same cost.
    import contactplan.pushing.polish as polish

    calls = []
    real = polish.solve_many

    def recording(programs, guesses, solver, options, threads=1):
        resumed = any(g is not None for g in guesses)
        calls.append((solver, resumed))
        if resumed:
            assert all(np.all(np.isfinite(g)) for g in guesses)
        return real(programs, guesses, solver, options, threads)

    monkeypatch.setattr(polish, "solve_many", recording)
    plans = {}
    for resumes in (0, 40):
        calls.clear()
        plans[resumes] = PushingPlanner().plan(_triangle(round={"snopt_major_iterations": 10, "snopt_resumes": resumes}))
        assert check_plan(plans[resumes].document) == []
        resumed = [name for name, resume in calls if resume]
        if resumes == 0:
            assert resumed == []
        else:
            assert resumed and set(resumed) == {"snopt"}
    assert plans[0].stats["nlp_solver"] == "ipopt"
    assert plans[40].stats["nlp_solver"] == "snopt"
    assert plans[40].cost == pytest.approx(plans[0].cost, rel=1e-6)


def test_path_bound_tightens_the_relaxation_bound_and_is_certified_by_a_restriction():
    from contactplan.gcs import restrict
    from contactplan.pushing.graph import BranchBuilder, ModeGraph

    problem = _triangle(max_contacts=2, certify={"path_bound_max_paths": 500})
    plan = PushingPlanner().plan(problem)
    bounds = plan.stats["bounds"]
    assert bounds["failed"] == 0 and bounds["path_count"] <= 500
    # Equal up to the solvers' relative tolerance where the branch relaxation is exact.
    assert bounds["relaxation"] <= bounds["paths"] * (1 + 1e-5) + 1e-6
    assert plan.lower_bound == max(bounds["relaxation"], bounds["paths"])
    assert plan.document["certificate"]["bound_kind"] == ("path" if bounds["paths"] > bounds["relaxation"] else plan.bound_kind.value)
    assert bounds["paths"] <= plan.cost * (1 + 1e-5) and plan.stats["restriction_cost"] <= plan.cost * (1 + 1e-5) + 2e-6
    assert plan.gap == pytest.approx((plan.cost - plan.lower_bound) / plan.lower_bound)
    assert check_plan(plan.document) == []
    # The bound is the restriction of a real path of the graph, solved again from scratch.
    # Here the best path lies in a localized branch (the least relaxation bound was there).
    builder = BranchBuilder(problem, problem.config.build, True, problem.config.build.branch_depth)  # every branch localized
    mg = ModeGraph.forest([builder.build(*sequence) for sequence in builder.sequences])
    path = tuple(bounds["best_path"])
    faces = [m.split("_")[1] for m in path if m.startswith("face_")]
    assert (faces[0] if len(faces) == 1 else f"{faces[0]}-{faces[1]}...") in plan.stats["localize"]["branches"]
    again = restrict(mg.graph_of(path), path, problem.config.solver)
    assert again.cost == pytest.approx(bounds["paths"], rel=1e-4)
    # Over the limit, the relaxation's bound is kept.
    kept = PushingPlanner().plan(_triangle(max_contacts=2, certify={"path_bound_max_paths": 1}))
    assert kept.stats["bounds"]["paths"] is None
    assert kept.lower_bound == pytest.approx(bounds["relaxation"], rel=1e-6)


def test_instance_selection_keeps_file_order_per_slider():
    from contactplan.pushing.instances import Instance, select_instances

    names = ["box", "tee", "box", "box", "tee"]
    instances = [Instance(k, n, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [-0.3, 0.0], [-0.3, 0.0]) for k, n in enumerate(names)]
    assert [i.index for i in select_instances(instances)] == [0, 1, 2, 3, 4]
    assert [i.index for i in select_instances(instances, limit=1)] == [0, 1]
    assert [i.index for i in select_instances(instances, ["box"], 2)] == [0, 2]
    assert select_instances(instances, ["nosuch"]) == []


def test_cli_flags_reach_the_planner_config():
    from contactplan.cli import build_parser
    from contactplan.cli.push import push_config

    base = ["push", "--slider", "box", "--start", "0.1,0,0", "--out", "unused"]
    args = build_parser().parse_args(base + ["--no-pose-moments", "--path-bound", "300", "--localize", "lazily", "--branch-depth", "1", "--paths", "7"])
    cfg = push_config(args)
    assert cfg.build.pose_moments is False and cfg.certify.path_bound_max_paths == 300 and cfg.build.localize == "lazily"
    assert cfg.build.branch_depth == 1 and cfg.round.num_paths == 7
    assert push_config(build_parser().parse_args(base + ["--localize", "all"])).build.localize == "all"
    assert push_config(build_parser().parse_args(base + ["--refine-gap", "0.2"])).refine.gap == 0.2
    assert push_config(build_parser().parse_args(base + ["--refine-gap", "-1"])).refine.gap is None
    assert push_config(build_parser().parse_args(base + ["--max-contacts", "2", "--improve", "0"])).model.max_contacts == 2
    default = push_config(build_parser().parse_args(base))
    assert default == PushingConfig()
    never = push_config(build_parser().parse_args(base + ["--localize", "none"]))
    assert never.build.localize == "none"
