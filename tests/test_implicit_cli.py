"""The ``implicit`` subcommand through a tiny argparse (as the top-level CLI wires it)."""

import argparse
import json

import pytest

from contactplan.errors import InputError
from contactplan.implicit import check_plan_file, make_task, task_to_dict
from contactplan.cli.implicit import add_parser, run


def _run(*argv: str) -> int:
    parser = argparse.ArgumentParser(prog="contactplan")
    add_parser(parser.add_subparsers(dest="command", required=True))
    return run(parser.parse_args(["implicit", *argv]))


def test_plan_files_and_summary(tmp_path, capsys):
    out = tmp_path / "line"
    assert _run("--task", "push-1d", "--out", str(out)) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert abs(summary["gap"]) < 1e-3
    document = json.loads((out / "plan.json").read_text())
    assert document["format"] == "contactplan.implicit.plan/1"
    assert document["relaxation"] == {"variant": "rlt", "sparsity": "band"}
    assert document["tightness"]["rank_one"] is True
    step = document["steps"][3]
    assert set(step["contacts"]["box:bottom/table"]) >= {"lambda_n", "lambda_f", "phi", "v_rel", "mode"}
    assert (out / "plan.png").stat().st_size > 0 and (out / "plan.gif").stat().st_size > 0
    assert check_plan_file(out / "plan.json") == []


def test_pattern_rounding_from_a_config_file(tmp_path, capsys):
    config = tmp_path / "task.json"
    config.write_text(json.dumps(task_to_dict(make_task("push-1d"))))
    out = tmp_path / "cfg"
    code = _run("--config", str(config), "--horizon", "6", "--rounding", "pattern", "--relaxation", "rlt",
                "--no-media", "--out", str(out))
    assert code == 0
    document = json.loads((out / "plan.json").read_text())
    assert document["rounding"] == "pattern" and len(document["steps"]) == 6
    assert not (out / "plan.gif").exists()


def _expect_exit_2(capsys, *argv, match):
    assert _run(*argv) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert match in err


def test_inconsistent_config_exits_2(tmp_path, capsys):
    data = task_to_dict(make_task("push-1d"))
    data["contacts"][0]["finger"] = "thumb"
    config = tmp_path / "bad.json"
    config.write_text(json.dumps(data))
    _expect_exit_2(capsys, "--config", str(config), "--out", str(tmp_path / "o"),
                   match="contacts[thumb/box:left].finger must be one of finger; got 'thumb'")


def test_unreachable_target_exits_2(tmp_path, capsys):
    _expect_exit_2(capsys, "--task", "push", "--horizon", "2", "--out", str(tmp_path / "o"),
                   match="body_targets[box].x must be reachable in 1 steps")


def test_infeasible_target_exits_2(tmp_path, capsys):
    data = task_to_dict(make_task("push-1d"))
    data["fingers"][0]["max_step"] = 0.04  # 9 steps × 4 cm cannot cover the 0.1 m gap + 0.3 m push
    config = tmp_path / "slow.json"
    config.write_text(json.dumps(data))
    _expect_exit_2(capsys, "--config", str(config), "--out", str(tmp_path / "o"), match="infeasible")
    assert not (tmp_path / "o" / "plan.json").exists()


def test_bad_files_exit_2(tmp_path, capsys):
    _expect_exit_2(capsys, "--config", str(tmp_path / "missing.json"), "--out", str(tmp_path / "o"),
                   match="cannot read task file")
    broken = tmp_path / "broken.json"
    broken.write_text("{not json")
    _expect_exit_2(capsys, "--config", str(broken), "--out", str(tmp_path / "o"), match="is not valid JSON")
    other = tmp_path / "other.json"
    other.write_text(json.dumps({"format": "contactplan.pushing.plan/1"}))
    with pytest.raises(InputError, match="expected 'contactplan.implicit.plan/1'"):
        check_plan_file(other)


def test_unknown_task_is_an_argparse_error(tmp_path):
    with pytest.raises(SystemExit) as exc:
        _run("--task", "juggle", "--out", str(tmp_path))
    assert exc.value.code == 2


def test_reference_starts_are_recorded(tmp_path, capsys):
    out = tmp_path / "ref"
    assert _run("--task", "push-1d", "--horizon", "6", "--reference", "3", "--no-media", "--out", str(out)) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    stats = json.loads((out / "plan.json").read_text())["stats"]
    assert stats["reference_starts"] == 3 and stats["reference_cost"] == pytest.approx(summary["reference_cost"])
    assert stats["reference_cost"] >= summary["lower_bound"] * (1 - 1e-5)
    _expect_exit_2(capsys, "--task", "push-1d", "--reference", "-1", "--out", str(tmp_path / "o"),
                   match="--reference must be a number of starts ≥ 0")


def test_link_finger_task_from_a_config_file(tmp_path, capsys):
    config = tmp_path / "link.json"
    config.write_text(json.dumps(task_to_dict(make_task("push-link"))))
    out = tmp_path / "link"
    assert _run("--config", str(config), "--relaxation", "eq", "--no-tightening", "--no-media", "--out", str(out)) == 0
    document = json.loads((out / "plan.json").read_text())
    assert document["task"]["fingers"][0]["type"] == "link"
    assert check_plan_file(out / "plan.json") == []
