"""Signals on the real command: SIGTERM / SIGINT stop the planner's child processes and end
the CLI with 143 / 130 and one line; a killed child is an error, not a silent restart; a
killed CLI takes its children with it. Every wait is bounded."""

from __future__ import annotations

import json
import os
import signal

import pytest

from cli_processes import BOX_PUSH, alive, children, error_lines, finish, start, wait_for, wait_for_children

pytestmark = pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="reads the process tree from /proc")


def _no_outputs(out) -> None:
    assert not (out / "plan.json").exists()
    assert [p.name for p in out.iterdir() if p.name != "contactplan.log"] == []  # no partial or temporary file


@pytest.mark.parametrize("signum, code, word", [(signal.SIGTERM, 143, "terminated"), (signal.SIGINT, 130, "interrupted")])
def test_a_signal_stops_the_planner_child_and_exits_with_one_line(tmp_path, signum, code, word):
    out = tmp_path / "out"
    cli = start(*BOX_PUSH, "--out", str(out))
    try:
        (child,) = wait_for_children(cli, 1)
        if signum == signal.SIGINT:
            os.killpg(cli.pid, signum)  # Ctrl-C at a terminal: the whole foreground process group
        else:
            os.kill(cli.pid, signum)  # kill PID
        returncode, stdout, stderr = finish(cli)
    finally:
        if cli.poll() is None:
            os.killpg(cli.pid, signal.SIGKILL)
    assert returncode == code
    assert error_lines(stderr) == [f"contactplan push: {word} ({signum.name}); child processes stopped, no partial files left"]
    assert "Traceback" not in stderr and stdout == ""
    assert wait_for(lambda: not alive(child), 1.5), f"the planner's process {child} is still running"
    _no_outputs(out)


def test_a_killed_planner_child_is_an_error_not_a_restart(tmp_path):
    out = tmp_path / "out"
    cli = start(*BOX_PUSH, "--out", str(out))
    try:
        (child,) = wait_for_children(cli, 1)
        os.kill(child, signal.SIGKILL)
        returncode, stdout, stderr = finish(cli)
    finally:
        if cli.poll() is None:
            os.killpg(cli.pid, signal.SIGKILL)
    assert returncode == 1
    assert error_lines(stderr) == [
        "contactplan push: planning failed: the planner's process was killed by SIGKILL (out of memory, or killed from outside)."
    ]
    _no_outputs(out)


def test_a_killed_cli_takes_its_planner_child_with_it(tmp_path):
    cli = start(*BOX_PUSH, "--out", str(tmp_path / "out"))
    try:
        (child,) = wait_for_children(cli, 1)
        os.kill(cli.pid, signal.SIGKILL)
        cli.wait(timeout=10)
        assert wait_for(lambda: not alive(child), 1.5), f"the planner's process {child} outlived the CLI"
    finally:
        if cli.poll() is None:
            os.killpg(cli.pid, signal.SIGKILL)


def test_sigterm_stops_every_process_of_a_batch(tmp_path):
    instances = tmp_path / "instances.json"
    starts = [[-0.15, 0.05, 1.2], [-0.12, 0.04, 0.4], [0.12, -0.05, -1.0], [-0.1, -0.1, 2.0]]
    instances.write_text(json.dumps({"instances": [{"slider": "box", "start": s} for s in starts]}))
    out = tmp_path / "batch"
    cli = start("push", "--instances", str(instances), "--workers", "2", "--out", str(out))
    try:
        planners = wait_for_children(cli, 2)
        os.kill(cli.pid, signal.SIGTERM)
        returncode, _, stderr = finish(cli)
    finally:
        if cli.poll() is None:
            os.killpg(cli.pid, signal.SIGKILL)
    assert returncode == 143
    assert error_lines(stderr) == ["contactplan push: terminated (SIGTERM); child processes stopped, no partial files left"]
    assert wait_for(lambda: not any(alive(p) for p in planners), 1.5), "a planner process outlived the batch"
    assert children(cli.pid) == []
    assert not (out / "summary.json").exists()
    assert not [p for p in out.rglob("*") if ".partial" in p.name]
