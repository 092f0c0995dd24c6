"""Output files: folders checked before any work starts, files written whole or not at all.

:func:`prepare_dir` creates an output folder and proves it writable (a user's ``--out``
that cannot be written is bad input, found before planning). :func:`atomic_path` and
:func:`write_text` write through a temporary file in the same folder that is renamed onto
the target only once it is complete (``os.replace`` is atomic on POSIX): a reader, or a
run stopped half-way, sees the old file or the new one, never a part of one.
"""

from __future__ import annotations

import json
import os
import tempfile
import uuid
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path

from contactplan.errors import InputError

PARTIAL_MARK = ".partial"
"""Part of every temporary file's name (``.plan.<id>.partial.json``)."""


def prepare_dir(path: str | Path, option: str = "--out", files: Iterable[str] = ()) -> Path:
    """Create the folder ``path`` (with its parents) and check that files can be created in it
    and that none of ``files`` exists there as something other than a regular file.

    Raises:
        InputError: naming ``option``, the folder and the reason (one line).
    """
    path = Path(path)
    where = f"{option} {str(path)!r}"
    if path.exists() and not path.is_dir():
        raise InputError(f"{where} is a file, not a folder.")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except NotADirectoryError:
        raise InputError(f"{where} cannot be created: a part of its path is a file, not a folder.") from None
    except OSError as exc:
        raise InputError(f"{where} cannot be created: {exc.strerror or exc}.") from None
    try:
        with tempfile.NamedTemporaryFile(dir=path, prefix=".contactplan-write-test-"):
            pass
    except OSError as exc:
        raise InputError(f"{where} is not writable: {exc.strerror or exc}.") from None
    for name in files:
        target = path / name
        if target.exists() and not target.is_file():
            raise InputError(f"{where}: {name} exists there and is not a file.")
    return path


@contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path`` (same suffix, so writers that infer the format
    from it still work); rename it onto ``path`` when the block ends normally, delete it when
    the block raises (including KeyboardInterrupt)."""
    path = Path(path)
    temporary = path.with_name(f".{path.stem}.{uuid.uuid4().hex[:8]}{PARTIAL_MARK}{path.suffix}")
    try:
        yield temporary
        os.replace(temporary, path)
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise


def write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` to ``path`` atomically (flushed to disk before the rename)."""
    path = Path(path)
    with atomic_path(path) as temporary:
        with open(temporary, "w", encoding="utf-8") as handle:
            handle.write(text)
            handle.flush()
            os.fsync(handle.fileno())
    return path


def write_json(path: str | Path, document: object, indent: int | None = 1) -> Path:
    """``document`` as JSON at ``path``, atomically."""
    return write_text(path, json.dumps(document, indent=indent) + "\n")
