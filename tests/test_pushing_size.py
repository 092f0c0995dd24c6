"""The graph's size counted before building: equal to what the build stage makes, refused above
the limits in well under a second (library and command line), and many-faced sliders planned."""

from __future__ import annotations

import json
import math
import time

import numpy as np
import pytest

from cli_processes import run
from contactplan import isolation
from contactplan.cli import main
from contactplan.errors import InputError
from contactplan.pushing.build import build
from contactplan.pushing.checker import check_plan
from contactplan.pushing.config import BuildOptions, ModelOptions, PushingConfig, SizeLimits
from contactplan.pushing.geometry import Slider, standard_slider
from contactplan.pushing.planner import PushingPlanner
from contactplan.pushing.problem import PushingProblem
from contactplan.pushing.size import check_size, estimate_size

BOX_AREA_M2 = 0.04


def regular_polygon(num_faces: int) -> np.ndarray:
    """The regular N-gon of the box's area, vertices at π(2i + 1)/N (the scaling study's)."""
    radius = math.sqrt(2 * BOX_AREA_M2 / (num_faces * math.sin(2 * math.pi / num_faces)))
    angles = math.pi * (2 * np.arange(num_faces) + 1) / num_faces
    return np.column_stack([radius * np.cos(angles), radius * np.sin(angles)])


def ngon(num_faces: int) -> Slider:
    return Slider.convex(f"ngon_{num_faces}", regular_polygon(num_faces))


@pytest.mark.parametrize(
    "slider, start, build_options",
    [
        (standard_slider("box"), [-0.15, 0.05, 1.2], {}),
        (standard_slider("tee"), [0.1, 0.1, 1.0], {}),
        (standard_slider("triangle"), [0.1, -0.1, -0.5], {"branch_depth": 0}),
        (ngon(6), [0.12, 0.1, 0.3], {"localize": "all"}),
    ],
    ids=["box", "tee", "triangle-tree", "hexagon-localized"],
)
def test_the_count_is_the_built_graph(slider, start, build_options):
    problem = PushingProblem(slider, start, [0, 0, 0], config=PushingConfig(build=BuildOptions(**build_options)))
    estimate = estimate_size(problem)
    size = build(problem).size
    assert estimate.complete
    # Counted, not modelled: the factor is 1.
    assert (estimate.vertices, estimate.edges, estimate.branches) == (size.vertices, size.edges, size.branches)
    assert estimate.psd_blocks == size.psd_block_copies
    assert estimate.max_contacts == size.max_contacts
    assert estimate.memory_gb > 0 and estimate.time_s > 0


def test_a_graph_above_a_limit_is_refused_before_anything_is_built(monkeypatch):
    def forbidden(*args, **kwargs):
        raise AssertionError("the graph was built")

    monkeypatch.setattr("contactplan.pushing.graph.BranchBuilder.build", forbidden)
    options = BuildOptions(limits=SizeLimits(max_psd_blocks=100))
    problem = PushingProblem(standard_slider("box"), [-0.15, 0.05, 1.2], [0, 0, 0], config=PushingConfig(build=options))
    with pytest.raises(InputError, match=r"too large to build: 3\d\d vertices, .* 152 PSD blocks solved .*PSD blocks 152 > max_psd_blocks 100.*--max-contacts 2"):
        build(problem)
    with pytest.raises(InputError, match="too large"):
        PushingPlanner().plan(problem)


def test_counting_stops_above_the_limit_and_says_so():
    problem = PushingProblem(ngon(24), [0.1, 0.1, 0.3], [0, 0, 0], config=PushingConfig(build=BuildOptions(limits=SizeLimits(max_edges=50_000))))
    full = estimate_size(problem)
    with pytest.raises(InputError, match=r"≥ \d+ edges.*edges \d+ > max_edges 50000.*--branch-depth 0") as caught:
        check_size(problem)
    counted = int(str(caught.value).split("≥ ")[2].split(" ")[0])
    assert 50_000 < counted < full.edges


def test_the_command_line_refuses_in_well_under_a_second_with_exit_2(monkeypatch, capsys, tmp_path):
    def forbidden(*args, **kwargs):
        raise AssertionError("a planner process started")

    monkeypatch.setattr(isolation, "run_in_child", forbidden)
    started = time.perf_counter()
    code = main(["-q", "push", "--slider", "box", "--start=-0.15,0.05,1.2", "--max-psd-blocks", "100", "--out", str(tmp_path / "out")])
    elapsed = time.perf_counter() - started
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "Traceback" not in err[0]
    assert "152 PSD blocks solved" in err[0] and "max_psd_blocks 100" in err[0] and "--max-contacts" in err[0]
    assert elapsed < 1.0, elapsed
    assert not (tmp_path / "out" / "plan.json").exists()


def test_bad_limits_are_one_line_and_exit_2(capsys, tmp_path):
    assert main(["-q", "push", "--slider", "box", "--start=0.1,0.1,0", "--max-memory-gb", "-1", "--out", str(tmp_path)]) == 2
    assert "SizeLimits.max_memory_gb must be a positive" in capsys.readouterr().err
    with pytest.raises(InputError):
        SizeLimits(max_psd_blocks=0)


def test_a_40_gon_near_circle_is_refused_within_5_s(tmp_path):
    slider_file = tmp_path / "circle40.json"
    slider_file.write_text(json.dumps({"vertices": regular_polygon(40).tolist()}))
    started = time.perf_counter()
    done = run("push", "--vertices", str(slider_file), "--start=0.1,0.1,0.5", "--out", str(tmp_path / "out"), timeout=60)
    elapsed = time.perf_counter() - started
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2 and len(lines) == 1, done.stderr
    assert "too large to build" in lines[0] and "predicted" in lines[0] and "--branch-depth 0" in lines[0]
    assert elapsed < 5.0, elapsed


def test_limits_can_be_lifted_on_the_command_line(monkeypatch, tmp_path):
    from contactplan.cli import push

    args = ["push", "--slider", "box", "--start=0.1,0.1,0", "--out", str(tmp_path)]
    parser_args = _parse(args + ["--no-size-limits"])
    assert push.push_config(parser_args).build.limits == SizeLimits(None, None, None, None)
    parser_args = _parse(args + ["--max-psd-blocks", "7", "--max-time-s", "60"])
    limits = push.push_config(parser_args).build.limits
    assert (limits.max_psd_blocks, limits.max_time_s, limits.max_memory_gb) == (7, 60.0, SizeLimits().max_memory_gb)


def _parse(argv):
    import argparse

    from contactplan.cli import push

    parser = argparse.ArgumentParser()
    push.add_parser(parser.add_subparsers())
    return parser.parse_args(argv)


def test_the_automatic_route_slack_is_1_unless_the_routes_multiply():
    box = PushingProblem(standard_slider("box"), [-0.15, 0.05, 1.2], [0, 0, 0])
    tee = PushingProblem(standard_slider("tee"), [0.1, 0.1, 1.0], [0, 0, 0])
    assert (box.route_slack, box.max_contacts, tee.route_slack, tee.max_contacts) == (1, 3, 1, 2)
    many = PushingProblem(ngon(12), [0.12, 0.08, 0.6], [0, 0, 0])
    assert many.max_contacts == 2 and many.route_slack == 0
    assert estimate_size(many, route_slack=1).edges > many.config.model.auto_slack_edges
    assert estimate_size(many).edges < estimate_size(many, route_slack=1).edges / 5
    fixed = PushingProblem(ngon(12), [0.12, 0.08, 0.6], [0, 0, 0], config=PushingConfig(model=ModelOptions(route_slack=1, max_contacts=1)))
    assert (fixed.route_slack, fixed.max_contacts) == (1, 1)


@pytest.mark.slow
def test_a_12_gon_plans_and_passes_the_checker():
    problem = PushingProblem(ngon(12), [0.12, 0.08, 0.6], [0, 0, 0])
    plan = PushingPlanner().plan(problem)
    assert check_plan(plan.document) == []
    assert 0 < plan.lower_bound <= plan.cost + 1e-6
    assert plan.stats["size_estimate"]["edges"] == plan.stats["problem_size"]["edges"]
    stated = plan.document["certificate"]["problem_class"]
    assert (stated["max_contacts"], stated["route_slack"]) == (2, 0)
