"""Errors of the command line: one line, exit 2 for the user's input (found before any work),
exit 1 for an internal failure, no traceback unless -v; plan files written whole or not at all."""

from __future__ import annotations

import json

import pytest

from contactplan import isolation, outputs
from contactplan.cli import check, main

from handmade_plans import RHO, knot, plan_document, push_knots


def _valid_plan() -> dict:
    return plan_document([knot(0.0, [0.0, 0.0, 0.0], (-0.3, 0.0)), *push_knots(0.0, 0.0, 0.01 / RHO, steps=4, t0=1.0)])


@pytest.fixture
def no_work(monkeypatch):
    """Fail the test if a planner child or a simulation starts."""

    def forbidden(*args, **kwargs):
        raise AssertionError("work started before the output folder was checked")

    monkeypatch.setattr(isolation, "run_in_child", forbidden)
    import contactplan.sim

    monkeypatch.setattr(contactplan.sim, "simulate_plan", forbidden)
    monkeypatch.setattr(contactplan.sim, "simulate_closed_loop", forbidden)
    import contactplan.implicit.planner

    monkeypatch.setattr(contactplan.implicit.planner, "plan", forbidden)


def _one_line(capsys, code, *argv):
    assert main(list(argv)) == code
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def _bad_outs(tmp_path):
    a_file = tmp_path / "a_file"
    a_file.write_text("")
    return {"--out is a file": a_file, "--out under a file": a_file / "out"}


@pytest.mark.parametrize("case", ["--out is a file", "--out under a file"])
def test_an_unwritable_out_is_one_line_and_exit_2_before_planning(tmp_path, capsys, no_work, case):
    out = _bad_outs(tmp_path)[case]
    line = _one_line(capsys, 2, "-q", "push", "--slider", "box", "--start=-0.15,0.05,1.2", "--out", str(out))
    assert line.startswith("contactplan push: error: --out") and str(out) in line


def test_every_subcommand_checks_its_output_folder_first(tmp_path, capsys, no_work):
    out = _bad_outs(tmp_path)["--out under a file"]
    plan = tmp_path / "plan.json"
    plan.write_text(json.dumps(_valid_plan()))
    instances = tmp_path / "instances.json"
    instances.write_text(json.dumps({"instances": [{"slider": "box", "start": [-0.15, 0.05, 1.2]}]}))
    for argv in (
        ["simulate", str(plan), "--out", str(out)],
        ["push", "--instances", str(instances), "--out", str(out)],
        ["implicit", "--task", "push-1d", "--out", str(out)],
    ):
        assert "cannot be created: a part of its path is a file" in _one_line(capsys, 2, "-q", *argv)
    assert not out.exists()


def test_usage_errors_are_one_line(capsys):
    assert _one_line(capsys, 2, "push", "--slider", "box") == (
        "contactplan: error: the following arguments are required: --out (see: contactplan push --help)"
    )
    assert "invalid choice: 'juggle'" in _one_line(capsys, 2, "juggle")


def test_an_internal_error_is_one_line_exit_1_and_its_traceback_needs_v(tmp_path, capsys, monkeypatch):
    from contactplan.cli import push

    def broken(args, config):
        raise KeyError("a bug")

    monkeypatch.setattr(push, "_problem", broken)
    argv = ["push", "--slider", "box", "--start", "0.1,0,0", "--out", str(tmp_path)]
    line = _one_line(capsys, 1, *argv)
    assert line.startswith("contactplan push: internal error: KeyError: 'a bug'") and "-v" in line
    assert main(["-v", *argv]) == 1
    err = capsys.readouterr().err
    assert "Traceback (most recent call last)" in err and "KeyError: 'a bug'" in err


def test_an_infeasible_problem_is_bad_input(tmp_path, capsys, monkeypatch):
    from contactplan.errors import InfeasibleProblemError

    def infeasible(problem, plan=None):
        raise InfeasibleProblemError("the GCS relaxation is infeasible: the goal cannot be reached")

    monkeypatch.setattr(isolation, "plan_in_child", infeasible)
    line = _one_line(capsys, 2, "-q", "push", "--slider", "box", "--start", "0.1,0,0", "--out", str(tmp_path))
    assert line == "contactplan push: no plan exists: the GCS relaxation is infeasible: the goal cannot be reached"


def test_a_plan_file_is_written_whole_or_not_at_all(tmp_path):
    target = outputs.write_json(tmp_path / "plan.json", {"cost": 1.0})
    with pytest.raises(TypeError):
        outputs.write_json(target, {"cost": object()})  # fails half-way through serializing
    assert json.loads(target.read_text()) == {"cost": 1.0}
    with pytest.raises(KeyboardInterrupt):
        with outputs.atomic_path(tmp_path / "plan.gif") as temporary:
            temporary.write_bytes(b"GIF89a half a frame")
            raise KeyboardInterrupt
    assert sorted(p.name for p in tmp_path.iterdir()) == ["plan.json"]


def test_a_failing_animation_leaves_no_media_file(tmp_path):
    import numpy as np

    from contactplan.viz.media import Frames, encode

    def render(i):
        if i == 5:
            raise RuntimeError("the renderer failed")
        return np.full((40, 60, 3), 10 * i, dtype=np.uint8)

    with pytest.raises(RuntimeError, match="renderer failed"):
        encode(Frames(10, 10, render), [tmp_path / "a.gif", tmp_path / "a.mp4"])
    assert list(tmp_path.iterdir()) == []
    gif, mp4 = encode(Frames(10, 10, lambda i: np.full((41, 61, 3), 20 * i, dtype=np.uint8)), [tmp_path / "b.gif", tmp_path / "b.mp4"])
    from PIL import Image

    with Image.open(gif) as image:
        assert image.n_frames == 10 and image.size == (61, 41)
    import imageio_ffmpeg

    reader = imageio_ffmpeg.read_frames(str(mp4))
    meta = next(reader)
    assert meta["size"] == (62, 42) and sum(1 for _ in reader) == 10  # padded to even sizes for yuv420p


def test_check_load_plan_names_what_a_file_is(tmp_path):
    path = tmp_path / "x.json"
    path.write_text('"a string"')
    with pytest.raises(ValueError, match="is not a plan file: a JSON string"):
        check.load_plan(path)


def test_a_goal_at_the_start_reports_the_plans_modes_and_no_negative_zero_gap(tmp_path, capsys, monkeypatch):
    """What the planner returns for a goal equal to the start (one free mode, the cost under the
    bound by the solver's tolerance), as the summary and the stage line report it."""
    from contactplan.pushing.plan import Plan

    document = plan_document([knot(0.0, [0.0, 0.0, 0.0], (-0.3, 0.0)), knot(1.0, [0.0, 0.0, 0.0], (-0.3, 0.0))])
    document.update(modes=["free_start2_r2"], lower_bound=0.038233199172968205, cost=0.03823307622181023,
                    gap=-3.2158218678161794e-06, stats={"times": {"total": 1.0}})
    monkeypatch.setattr(isolation, "plan_in_child", lambda problem, plan=None: Plan(document))
    assert main(["push", "--slider", "box", "--start", "0,0,0", "--no-media", "--out", str(tmp_path)]) == 0
    captured = capsys.readouterr()
    summary = json.loads(captured.out)
    assert summary["modes"] == json.loads((tmp_path / "plan.json").read_text())["modes"] == ["free_start2_r2"]
    assert "gap 0.00 %, 0 contact(s)" in captured.err and "-0.00" not in captured.err


@pytest.mark.slow
def test_a_goal_at_the_start_end_to_end(tmp_path):
    from cli_processes import run

    done = run("push", "--slider", "box", "--start", "0,0,0", "--no-media", "--out", str(tmp_path))
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout)
    document = json.loads((tmp_path / "plan.json").read_text())
    assert summary["modes"] == document["modes"] and all(not m.startswith("face") for m in document["modes"])
    assert "-0.00" not in done.stderr and abs(document["gap"]) < 1e-3
