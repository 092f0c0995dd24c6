"""What every subcommand that writes files does first, and how it reports numbers."""

from __future__ import annotations

import math
import shlex
from collections.abc import Iterable
from pathlib import Path

from contactplan import logs, outputs


def open_output(folder: Path, args, files: Iterable[str] = (), option: str = "--out") -> Path:
    """Check the output ``folder`` (before any work; InputError if it cannot be written) and
    start appending this run's log to ``folder/contactplan.log``."""
    from contactplan import __version__

    folder = outputs.prepare_dir(folder, option, (*files, logs.LOG_FILE_NAME))
    command = shlex.join(getattr(args, "argv", None) or [str(getattr(args, "command", ""))])  # main sets argv
    logs.log_to_file(folder, f"contactplan {__version__}: {command}")
    return folder


def percent(gap: float | None) -> str:
    """A gap as a percentage; a gap below zero by less than 0.005 % (the cost under the bound
    by the solvers' tolerance) reads 0.00 %, never -0.00 %; no gap reads n/a."""
    if gap is None or not math.isfinite(gap):
        return "n/a"
    value = 100.0 * gap
    return f"{0.0 if -0.005 < value < 0.0 else value:.2f} %"


def media_written(log, write) -> dict:
    """Run ``write()`` (a media writer returning {kind: path}) and log one stage line naming
    the files and the time it took."""
    import time

    started = time.perf_counter()
    media = write()
    names = ", ".join(Path(path).name for path in media.values())
    logs.stage(log, "wrote %s in %.1f s", names, time.perf_counter() - started)
    return media
