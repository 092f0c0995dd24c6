"""Logging of the command line: a few stage lines on the console, everything in a log file.

Verbosity (``contactplan -q``, default, ``-v``, ``-vv``) decides what reaches the console
(stderr); the log file (:func:`log_to_file`, ``contactplan.log`` in every run's output
folder) always receives every INFO record of contactplan and every record of its
dependencies:

====== ==================================================================================
level  console
====== ==================================================================================
-1     warnings and errors of contactplan only (``-q``); no progress bars
0      stage lines, progress bars (on a terminal) and contactplan's warnings (the default)
1      every INFO record, dependencies' warnings (Drake, Python ``warnings``) too, with
       time and logger name (``-v``)
2      DEBUG as well (``-vv``)
====== ==================================================================================

A record is a *stage line* when it is logged with ``extra={"stage": True}`` (:func:`stage`)
or its message starts with ``[k/n]`` (the planners' stage convention) and it is not marked
``stage=False``; a record marked ``console=False`` goes to the log file only. Every logger outside
``contactplan``, and ``contactplan.child_output`` (what a child process printed), is a
dependency's: Drake routes its C++ log to the ``drake`` logger (kept at WARNING below -vv,
as spdlog's threshold follows it), :func:`configure` captures Python warnings into
``py.warnings``.

The console handler writes through ``tqdm.write`` so that a line never lands on a
progress bar's line.
"""

from __future__ import annotations

import logging
import re
import sys
from pathlib import Path

QUIET, DEFAULT, VERBOSE, DEBUG = -1, 0, 1, 2

CHILD_OUTPUT = "contactplan.child_output"
"""The logger of the lines a child process wrote to its stderr (a solver's banner, a panic)."""

LOG_FILE_NAME = "contactplan.log"

_STAGE_PREFIX = re.compile(r"^\[\d+/\d+\] ")
_OURS = "contactplan-cli"  # marks the handlers configure() installed, so that it can replace them
_verbosity = DEFAULT


def stage(logger: logging.Logger, message: str, *args) -> None:
    """Log a stage line (INFO, shown on the console at the default verbosity)."""
    logger.info(message, *args, extra={"stage": True})


def verbosity() -> int:
    """The verbosity set by the last :func:`configure` (DEFAULT before any)."""
    return _verbosity


def show_progress() -> bool:
    """Whether progress bars are drawn: on a terminal, at every verbosity but ``-q`` (into a
    file or a pipe a bar is only carriage returns; stage lines say the same once)."""
    return _verbosity > QUIET and sys.stderr.isatty()


def is_stage(record: logging.LogRecord) -> bool:
    """Marked ``stage=True``, or unmarked and starting with ``[k/n]``; ``stage=False`` never."""
    marked = getattr(record, "stage", None)
    return bool(marked) if marked is not None else bool(_STAGE_PREFIX.match(str(record.msg)))


def is_dependency(record: logging.LogRecord) -> bool:
    ours = record.name == "contactplan" or record.name.startswith("contactplan.")
    return not ours or record.name == CHILD_OUTPUT


class ConsoleFilter(logging.Filter):
    """What the console shows at a verbosity (see the module docstring)."""

    def __init__(self, level: int) -> None:
        super().__init__()
        self.level = level

    def filter(self, record: logging.LogRecord) -> bool:
        if getattr(record, "console", True) is False:
            return False
        if self.level >= DEBUG:
            return True
        if is_dependency(record):
            return self.level >= VERBOSE and record.levelno >= logging.WARNING
        if self.level >= VERBOSE:
            return record.levelno >= logging.INFO
        if record.levelno >= logging.WARNING:
            return True
        return self.level == DEFAULT and record.levelno == logging.INFO and is_stage(record)


class _TqdmHandler(logging.Handler):
    """Writes to the current ``sys.stderr`` through ``tqdm.write`` (clears and redraws bars)."""

    def emit(self, record: logging.LogRecord) -> None:
        try:
            from tqdm import tqdm

            tqdm.write(self.format(record), file=sys.stderr)
        except Exception:  # noqa: BLE001 -- logging must never raise
            self.handleError(record)


class _ConsoleFormatter(logging.Formatter):
    """Bare messages at the default verbosity ("warning: ..." for warnings); time, level and
    logger name from -v."""

    def __init__(self, level: int) -> None:
        detailed = level >= VERBOSE
        super().__init__("%(asctime)s %(levelname)s %(name)s: %(message)s" if detailed else "%(message)s", "%H:%M:%S")
        self.detailed = detailed

    def format(self, record: logging.LogRecord) -> str:
        text = super().format(record)
        if not self.detailed and record.levelno >= logging.WARNING:
            text = f"{record.levelname.lower()}: {text}"
        return text


def configure(level: int = DEFAULT) -> None:
    """Set up console logging at ``level`` (QUIET, DEFAULT, VERBOSE or DEBUG), replacing what
    an earlier call installed; removes an earlier log file handler too."""
    global _verbosity
    _verbosity = level
    package = logging.getLogger("contactplan")
    package.setLevel(logging.DEBUG if level >= DEBUG else logging.INFO)
    logging.getLogger("drake").setLevel(logging.DEBUG if level >= DEBUG else logging.WARNING)
    root = logging.getLogger()
    for handler in list(root.handlers):
        if getattr(handler, _OURS, False):
            root.removeHandler(handler)
            handler.close()
    console = _TqdmHandler()
    setattr(console, _OURS, True)
    console.addFilter(ConsoleFilter(level))
    console.setFormatter(_ConsoleFormatter(level))
    root.addHandler(console)
    if root.level > logging.INFO or root.level == logging.NOTSET:
        root.setLevel(logging.DEBUG if level >= DEBUG else logging.INFO)
    logging.captureWarnings(True)


def reset() -> None:
    """Remove what :func:`configure` and :func:`log_to_file` installed (the command line does
    at its end, so that a caller running it in-process keeps its own logging)."""
    global _verbosity
    root = logging.getLogger()
    for handler in [h for h in root.handlers if getattr(h, _OURS, False)]:
        root.removeHandler(handler)
        handler.close()
    logging.captureWarnings(False)
    _verbosity = DEFAULT


def log_to_file(folder: str | Path, header: str = "") -> Path:
    """Append every record from now on to ``folder/contactplan.log`` (created if needed;
    the folder must exist), starting with ``header``. Returns the file's path."""
    path = Path(folder) / LOG_FILE_NAME
    handler = logging.FileHandler(path, mode="a", encoding="utf-8")
    setattr(handler, _OURS, True)
    handler.setLevel(logging.DEBUG if _verbosity >= DEBUG else logging.INFO)
    handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s"))
    close_log_file()
    logging.getLogger().addHandler(handler)
    if header:
        logging.getLogger("contactplan.cli").info("%s", header)
    return path


def close_log_file() -> None:
    """Stop writing to the file :func:`log_to_file` opened."""
    root = logging.getLogger()
    for handler in [h for h in root.handlers if isinstance(h, logging.FileHandler) and getattr(h, _OURS, False)]:
        root.removeHandler(handler)
        handler.close()


def current_log_file() -> Path | None:
    """The file :func:`log_to_file` writes to, if any."""
    for handler in logging.getLogger().handlers:
        if isinstance(handler, logging.FileHandler) and getattr(handler, _OURS, False):
            return Path(handler.baseFilename)
    return None


def child_level() -> int:
    """The least level a child process must forward for this process's handlers."""
    return logging.getLogger("contactplan").getEffectiveLevel()
