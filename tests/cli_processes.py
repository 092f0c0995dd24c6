"""Running the real ``contactplan`` command in a subprocess and watching its process tree
(Linux ``/proc``), for the tests of signals, output and exit codes."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
BOX_PUSH = ["push", "--slider", "box", "--start=-0.15,0.05,1.2"]  # the demo: ~5-10 s of planning


def env() -> dict:
    """The environment of a CLI subprocess: this interpreter's path, one BLAS thread, Agg."""
    out = dict(os.environ, OPENBLAS_NUM_THREADS="1", MPLBACKEND="Agg", PYTHONUNBUFFERED="1")
    out["PYTHONPATH"] = os.pathsep.join(p for p in sys.path if p)
    return out


def command(*argv: str) -> list[str]:
    """The ``contactplan`` command (the console script's entry point, in this interpreter)."""
    return [sys.executable, "-c", "import sys; from contactplan.cli import main; sys.exit(main())", *argv]


def run(*argv: str, timeout: float = 600, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(command(*argv), capture_output=True, text=True, timeout=timeout, env=env(), cwd=cwd)


def start(*argv: str, cwd: Path | None = None) -> subprocess.Popen:
    """The CLI in its own session (its own process group, as a shell job would be)."""
    return subprocess.Popen(command(*argv), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env(),
                            cwd=cwd, start_new_session=True)


def _stat(pid: int) -> tuple[str, int] | None:
    """(state, parent pid) of a process, None if it does not exist."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except (FileNotFoundError, ProcessLookupError):
        return None
    fields = text[text.rindex(")") + 2:].split()
    return fields[0], int(fields[1])


def children(pid: int) -> list[int]:
    """The live (not zombie) child processes of ``pid``."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            stat = _stat(int(entry.name))
            if stat is not None and stat[1] == pid and stat[0] != "Z":
                found.append(int(entry.name))
    return found


def alive(pid: int) -> bool:
    """Running or sleeping: neither gone nor a zombie."""
    stat = _stat(pid)
    return stat is not None and stat[0] not in ("Z", "X")


def wait_for(predicate, timeout: float, interval: float = 0.05):
    """Poll ``predicate()`` until it returns something truthy; that value, or None at the timeout."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(interval)
    return None


def wait_for_children(process: subprocess.Popen, count: int, timeout: float = 60) -> list[int]:
    found = wait_for(lambda: (lambda c: c if len(c) >= count else None)(children(process.pid)), timeout)
    assert found, f"the CLI started fewer than {count} child process(es) within {timeout} s"
    return found


def finish(process: subprocess.Popen, timeout: float = 30) -> tuple[int, str, str]:
    """Wait (bounded) for the CLI to end; kill its group if it does not."""
    try:
        out, err = process.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, 9)
        out, err = process.communicate()
        raise AssertionError(f"the CLI did not end within {timeout} s of the signal; stderr:\n{err}") from None
    return process.returncode, out, err


def error_lines(stderr: str) -> list[str]:
    """stderr without the stage lines the CLI prints before the error."""
    return [line for line in stderr.splitlines() if line.strip() and not line.startswith(("[", "planning"))]
