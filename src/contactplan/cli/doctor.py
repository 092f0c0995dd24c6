"""``contactplan doctor``: what this installation runs on, to paste into a bug report.

Prints contactplan's version and location, Python, the platform, Drake and the other
dependencies, which solvers Drake can use (MOSEK: whether a licence is configured), which
ffmpeg writes the MP4s, and where the robot models and sliders come from. Exit code 1 when
something the default commands need is missing (Clarabel, SNOPT, IPOPT, an ffmpeg).
"""

from __future__ import annotations

import importlib.metadata
import os
import platform
import sys
from pathlib import Path

DEPENDENCIES = ("numpy", "scipy", "matplotlib", "shapely", "pillow", "tqdm", "imageio-ffmpeg", "clarabel")
SOLVERS = ("Clarabel", "Scs", "Csdp", "Snopt", "Ipopt")
REQUIRED_SOLVERS = ("Clarabel", "Snopt", "Ipopt")


def add_parser(sub) -> None:
    sub.add_parser("doctor", help="print versions, solvers, ffmpeg and model sources (for bug reports)")


def _version(name: str) -> str:
    try:
        return importlib.metadata.version(name)
    except importlib.metadata.PackageNotFoundError:
        return "not installed"


def _solvers() -> tuple[str, list[str]]:
    """One line of solver availability, and the required solvers that are missing."""
    import pydrake.solvers as solvers

    parts, missing = [], []
    for name in SOLVERS:
        usable = getattr(solvers, f"{name}Solver")().enabled()
        parts.append(f"{name.lower()} {'yes' if usable else 'no'}")
        if name in REQUIRED_SOLVERS and not usable:
            missing.append(name.lower())
    mosek = solvers.MosekSolver()
    if not mosek.available():
        parts.append("mosek: not in this drake build")
    elif not mosek.enabled():
        parts.append("mosek: licence no (MOSEKLM_LICENSE_FILE not set)")
    else:
        valid = solvers.MosekSolver.AcquireLicense().is_valid()
        parts.append(f"mosek: licence {'yes' if valid else 'no (invalid)'} ({os.environ.get('MOSEKLM_LICENSE_FILE')})")
    return ", ".join(parts), missing


def ffmpeg_source() -> tuple[str, bool]:
    """Which ffmpeg writes MP4s and where it comes from; False when there is none."""
    from contactplan.viz.media import ffmpeg_executable

    try:
        exe = ffmpeg_executable()
    except RuntimeError as exc:
        return f"none ({exc})", False
    import imageio_ffmpeg

    if os.environ.get("IMAGEIO_FFMPEG_EXE"):
        source = "IMAGEIO_FFMPEG_EXE"
    elif Path(exe).resolve().is_relative_to(Path(imageio_ffmpeg.__file__).resolve().parent):
        source = f"the imageio-ffmpeg {_version('imageio-ffmpeg')} wheel"
    else:
        source = "the system (PATH)"
    return f"{exe} (ffmpeg {imageio_ffmpeg.get_ffmpeg_version()}, from {source})", True


def models_source() -> str:
    """Where the robot models come from: shipped in the package, or Drake's download."""
    try:
        from contactplan import models
    except ImportError:
        return "none shipped with contactplan (scenes are built from the plan file; no robot model)"
    try:
        return f"shipped with contactplan: {models.drake_models_path()}"
    except (AttributeError, FileNotFoundError) as exc:
        return f"contactplan.models is incomplete: {exc}"


def _sliders() -> str:
    from contactplan.pushing.geometry import STANDARD_SLIDERS

    data = Path(__file__).resolve().parent.parent / "data"
    return f"{len(STANDARD_SLIDERS)} shipped ({', '.join(STANDARD_SLIDERS)}) in {data}"


def report() -> tuple[list[tuple[str, str]], list[str]]:
    """The (key, value) rows of the report, and what is missing."""
    import contactplan

    solver_line, missing = _solvers()
    ffmpeg_line, has_ffmpeg = ffmpeg_source()
    if not has_ffmpeg:
        missing.append("ffmpeg")
    import pydrake

    rows = [
        ("contactplan", f"{contactplan.__version__} ({Path(contactplan.__file__).resolve().parent})"),
        ("python", f"{platform.python_version()} ({sys.executable})"),
        ("platform", f"{platform.platform()}, {os.cpu_count()} CPUs"),
        ("drake", f"{_version('drake')} ({Path(pydrake.__file__).resolve().parent})"),
        ("packages", ", ".join(f"{name} {_version(name)}" for name in DEPENDENCIES)),
        ("solvers", solver_line),
        ("ffmpeg", ffmpeg_line),
        ("robot models", models_source()),
        ("sliders", _sliders()),
        ("threads", f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS', 'unset')}"),
    ]
    return rows, missing


def run(args) -> int:
    rows, missing = report()
    width = max(len(key) for key, _ in rows)
    for key, value in rows:
        print(f"{key:<{width}}  {value}")
    if missing:
        print(f"missing: {', '.join(missing)}", file=sys.stderr)
        return 1
    return 0
