"""``contactplan check`` on files that are not plans, on several files; ``contactplan simulate``
refuses a plan that fails the checker."""

from __future__ import annotations

import json

import pytest

from contactplan.cli import main

from handmade_plans import RHO, knot, plan_document, push_knots


def _valid_plan() -> dict:
    return plan_document([knot(0.0, [0.0, 0.0, 0.0], (-0.3, 0.0)), *push_knots(0.0, 0.0, 0.01 / RHO, steps=4, t0=1.0)])


def _teleporting_plan() -> dict:
    plan = _valid_plan()
    plan["knots"][3]["slider"][0] += 0.05
    return plan


@pytest.mark.parametrize(
    "content, what",
    [
        ("[1, 2]", "a JSON list"),
        ("{}", 'a JSON object without a "format"'),
        ('{"format": "contactplan.pushing.sim/1"}', "a JSON object with format 'contactplan.pushing.sim/1'"),
        ("garbage", "not JSON (Expecting value at line 1)"),
        ("3.5", "a JSON float"),
    ],
)
def test_a_file_that_is_not_a_plan_is_one_line_and_exit_2(tmp_path, capsys, content, what):
    path = tmp_path / "not_a_plan.json"
    path.write_text(content)
    assert main(["check", str(path)]) == 2
    captured = capsys.readouterr()
    assert captured.err.strip() == (
        f"contactplan check: error: {str(path)!r} is not a plan file: {what}"
        + ("." if what.startswith("not JSON") else
           ", expected an object with \"format\": 'contactplan.pushing.plan/1' or 'contactplan.implicit.plan/1'.")
    )
    assert captured.out == ""


def test_check_takes_several_files_and_reports_each(tmp_path, capsys):
    good, bad, missing = tmp_path / "good.json", tmp_path / "bad.json", tmp_path / "missing.json"
    good.write_text(json.dumps(_valid_plan()))
    bad.write_text(json.dumps(_teleporting_plan()))
    assert main(["check", str(good)]) == 0
    assert main(["check", str(good), str(bad)]) == 1
    out = capsys.readouterr().out
    assert f"{good}: OK" in out and f"{bad}: " in out and "violation(s)" in out and "VIOLATION [" in out
    assert main(["check", str(bad), str(missing), str(good)]) == 2  # a file that is not a plan wins
    captured = capsys.readouterr()
    assert captured.err.strip() == f"contactplan check: error: cannot read plan file {str(missing)!r}: No such file or directory."
    assert f"{good}: OK" in captured.out and f"{bad}: " in captured.out


def test_simulate_refuses_a_plan_that_fails_the_checker(tmp_path, capsys, monkeypatch):
    import contactplan.sim

    def forbidden(*args, **kwargs):
        raise AssertionError("a plan that fails the checker was simulated")

    monkeypatch.setattr(contactplan.sim, "simulate_plan", forbidden)
    monkeypatch.setattr(contactplan.sim, "simulate_closed_loop", forbidden)
    path = tmp_path / "plan.json"
    path.write_text(json.dumps(_teleporting_plan()))
    for closed_loop in ([], ["--closed-loop"]):
        assert main(["simulate", str(path), *closed_loop]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and "Traceback" not in err
        assert err.startswith(f"contactplan simulate: error: {str(path)!r} fails the checker (") and "the first [" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["plan.json"]


def test_simulate_refuses_files_that_are_not_pushing_plans(tmp_path, capsys):
    path = tmp_path / "list.json"
    path.write_text("[]")
    assert main(["simulate", str(path)]) == 2
    assert "is not a plan file: a JSON list" in capsys.readouterr().err
    implicit = tmp_path / "implicit.json"
    implicit.write_text(json.dumps({"format": "contactplan.implicit.plan/1"}))
    assert main(["simulate", str(implicit)]) == 2
    assert "simulate executes contactplan.pushing.plan/1 plans" in capsys.readouterr().err
