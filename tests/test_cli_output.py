"""What the real command prints: a few stage lines by default, -q / -v for less or more,
dependencies' warnings in the log file every run writes into its output folder, progress bars
that no log line lands on, and a plan's files and summary (real plans, real simulations)."""

from __future__ import annotations

import fcntl
import json
import logging
import os
import pty
import struct
import subprocess
import termios
import time

import pytest

from cli_processes import command, env, run

from contactplan import logs
from handmade_plans import RHO, knot, plan_document, push_knots



@pytest.fixture(scope="module")
def pushed(tmp_path_factory):
    """One real ``contactplan push`` at the default verbosity: (completed process, out dir)."""
    out = tmp_path_factory.mktemp("push") / "out"
    done = run("push", "--slider", "triangle", "--start=-0.1,0.05,0.3", "--out", str(out))
    assert done.returncode == 0, done.stderr
    return done, out


def test_a_plan_prints_a_few_stage_lines_and_logs_everything_to_its_folder(pushed):
    done, out = pushed
    lines = done.stderr.splitlines()
    assert 8 <= len(lines) <= 10, done.stderr
    assert lines[0] == f"planning a push of 'triangle'; log: {out / 'contactplan.log'}"
    stages = ("build", "relax", "round", "refine", "certify")
    assert [line.split(":")[0] for line in lines[1:6]] == [f"[{k}/5] {name}" for k, name in enumerate(stages, 1)]
    assert lines[-2].startswith("plan: cost ") and lines[-2].endswith(f"-> {out / 'plan.json'}")
    assert lines[-1].startswith("wrote plan.png, plan.gif, plan.mp4 in ")
    assert not any(word in done.stderr for word in ("INFO", "drake", "Traceback", "\r"))
    log = (out / "contactplan.log").read_text().splitlines()
    assert "contactplan.cli: contactplan " in log[0] and log[0].endswith(f"push --slider triangle --start=-0.1,0.05,0.3 --out {out}")
    assert sum(" INFO contactplan.gcs.shortest_path: GCS relaxation: lower bound" in line for line in log) >= 2
    assert len(log) > 2 * len(lines)


def test_the_summary_and_the_plan_file_agree(pushed):
    done, out = pushed
    summary = json.loads(done.stdout)
    document = json.loads((out / "plan.json").read_text())
    assert summary["modes"] == document["modes"] and summary["gap"] == document["gap"]
    assert summary["cost"] == document["cost"] and summary["lower_bound"] == document["lower_bound"]


def test_the_plan_gets_a_gif_and_an_mp4_of_the_same_frames(pushed):
    import imageio_ffmpeg
    from PIL import Image

    _, out = pushed
    with Image.open(out / "plan.gif") as gif:
        frames = gif.n_frames
        assert gif.info["duration"] == 50 and 100 <= frames <= 150  # 20 fps, 5-7.5 s
    reader = imageio_ffmpeg.read_frames(str(out / "plan.mp4"))
    meta = next(reader)
    assert meta["fps"] == 20 and sum(1 for _ in reader) == frames
    assert sorted(p.name for p in out.iterdir()) == ["contactplan.log", "plan.gif", "plan.json", "plan.mp4", "plan.png"]


@pytest.fixture(scope="module")
def handmade_plan(tmp_path_factory):
    path = tmp_path_factory.mktemp("sim") / "plan.json"
    path.write_text(json.dumps(plan_document([knot(0.0, [0.0, 0.0, 0.0], (-0.3, 0.0)),
                                              *push_knots(0.0, 0.0, 0.01 / RHO, steps=4, t0=1.0)])))
    return path


@pytest.mark.parametrize("flag", ["", "-q", "-v"])
def test_verbosity_of_a_simulation(handmade_plan, tmp_path, flag):
    out = tmp_path / "sim"
    done = run(*([flag] if flag else []), "simulate", str(handmade_plan), "--robot", "finger", "--no-media", "--out", str(out))
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["final_position_error_m"] < 0.005
    log = (out / "contactplan.log").read_text()
    assert "INFO contactplan.sim.open_loop: simulating 2.2 s of plan" in log and "INFO contactplan.sim.record: open loop: final error" in log
    stderr = done.stderr.splitlines()
    if flag == "-q":
        assert stderr == []
    elif flag == "":
        assert stderr == [f"simulating {handmade_plan} on the finger in Drake, open loop",
                          f"final error {stderr[1].split('final error ')[1]}"]
        assert stderr[1].endswith(f"-> {out / 'sim.json'}")
    else:
        assert sum(" INFO contactplan.sim." in line for line in stderr) >= 2


@pytest.mark.parametrize("level", [logs.DEFAULT, logs.VERBOSE])
def test_dependencies_warnings_go_to_the_log_file_and_reach_the_console_only_with_v(tmp_path, capsys, level):
    import warnings

    logs.configure(level)
    try:
        logs.log_to_file(tmp_path, "header")
        logging.getLogger("drake").warning("a warning of Drake's C++ log")
        warnings.warn("a deprecation in a dependency", DeprecationWarning, stacklevel=1)
        logging.getLogger("contactplan.sim").info("an info record of contactplan")
    finally:
        logs.close_log_file()
        logs.reset()
    log = (tmp_path / logs.LOG_FILE_NAME).read_text()
    assert "WARNING drake: a warning of Drake's C++ log" in log and "a deprecation in a dependency" in log
    assert "INFO contactplan.sim: an info record of contactplan" in log
    console = capsys.readouterr().err
    if level == logs.DEFAULT:
        assert console == ""
    else:
        assert "drake: a warning of Drake's C++ log" in console and "a deprecation in a dependency" in console


def _on_a_terminal(argv: list[str], timeout: float = 120) -> tuple[int, str]:
    """Run the CLI with its stderr on a pseudo-terminal; (exit code, what the terminal got)."""
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 40, 120, 0, 0))  # 40 rows, 120 columns
    process = subprocess.Popen(command(*argv), stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=slave, env=env())
    os.close(slave)
    chunks, deadline = [], time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            data = os.read(master, 4096)
        except OSError:  # EIO: the terminal's other end is closed
            break
        if not data:
            break
        chunks.append(data)
    os.close(master)
    try:
        process.wait(timeout=10)
    except subprocess.TimeoutExpired:
        process.kill()
        raise
    return process.returncode, b"".join(chunks).decode(errors="replace")


def test_warnings_do_not_land_on_the_progress_bars_line(tmp_path):
    instances = tmp_path / "instances.json"  # every instance fails before planning: no solver time
    instances.write_text(json.dumps({"instances": [{"slider": "nosuch", "start": [0, 0, 0]},
                                                   {"slider": "box", "start": [-0.2, 0, 0]},
                                                   {"slider": "nosuch", "start": [0.1, 0, 0]}]}))
    code, terminal = _on_a_terminal(["push", "--instances", str(instances), "--out", str(tmp_path / "out")])
    assert code == 1
    assert "pushing plans: 100%" in terminal
    warnings = [segment for line in terminal.replace("\r\n", "\n").split("\n") for segment in line.split("\r")
                if "warning: instance" in segment]
    assert len(warnings) == 3
    assert all(segment.startswith("warning: instance ") for segment in warnings), warnings  # nothing before it on its line
