"""Installation and what a user sees first: --version, doctor, the setup scripts finding a
Python, the docs pointing at files the repository ships, and the wheel's contents."""

from __future__ import annotations

import importlib.metadata
import json
import os
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

import contactplan
from cli_processes import REPO, run

SCRIPTS = REPO / "scripts"


def test_version():
    done = run("--version")
    assert done.returncode == 0
    assert done.stdout.strip() == f"contactplan {contactplan.__version__}"
    assert importlib.metadata.version("contactplan") == contactplan.__version__


def test_doctor_prints_what_a_bug_report_needs():
    done = run("doctor")
    assert done.returncode == 0, done.stderr
    rows = dict(re.match(r"^(\S+(?: \S+)?)\s{2,}(.*)$", line).groups() for line in done.stdout.splitlines())
    assert rows["contactplan"].startswith(contactplan.__version__)
    assert rows["python"].startswith(".".join(map(str, sys.version_info[:3])))
    assert rows["drake"].startswith(importlib.metadata.version("drake"))
    for solver in ("clarabel yes", "snopt yes", "ipopt yes"):
        assert solver in rows["solvers"]
    assert re.search(r"mosek: (licence (yes|no)|not in this drake build)", rows["solvers"])
    exe = rows["ffmpeg"].split(" (ffmpeg ")[0]
    assert Path(exe).is_file() and "from the imageio-ffmpeg" in rows["ffmpeg"] or "IMAGEIO_FFMPEG_EXE" in rows["ffmpeg"]
    assert rows["robot models"]
    assert rows["sliders"].startswith("6 shipped (box, sugar_box")


def _fake_python(path: Path, version_ok: bool, log: Path) -> Path:
    """A stand-in interpreter: passes (or fails) the version check, makes a venv whose
    python is itself, and records every pip command in ``log``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(f"""#!/bin/bash
if [ "$1" = "-c" ]; then exit {0 if version_ok else 1}; fi
if [ "$1" = "--version" ]; then echo "Python 3.12.99"; exit 0; fi
if [ "$1" = "-m" ] && [ "$2" = "venv" ]; then mkdir -p "$3/bin"; cp "$0" "$3/bin/python"; exit 0; fi
if [ "$1" = "-m" ] && [ "$2" = "pip" ]; then shift 2; echo "pip $*" >> {log}; exit 0; fi
exit 3
""")
    path.chmod(0o755)
    return path


def _bare_path(tmp_path: Path) -> str:
    """A PATH with the few tools the scripts use and no python."""
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    for tool in ("bash", "dirname", "sort", "ls", "touch", "cat", "mkdir", "cp"):
        os.symlink(shutil.which(tool), bin_dir / tool)
    return str(bin_dir)


def test_find_python_takes_pyenv_versions_without_pyenv_on_path(tmp_path):
    log = tmp_path / "pip.log"
    home = tmp_path / "home"
    _fake_python(home / ".pyenv/versions/3.11.9/bin/python", False, log)
    newest = _fake_python(home / ".pyenv/versions/3.12.4/bin/python", True, log)
    _fake_python(home / ".pyenv/versions/3.12.10/bin/python", True, log)
    env = {"HOME": str(home), "PATH": _bare_path(tmp_path)}
    found = subprocess.run(["bash", str(SCRIPTS / "find_python.sh")], capture_output=True, text=True, env=env, timeout=30)
    assert found.returncode == 0, found.stderr
    assert found.stdout.strip() == str(home / ".pyenv/versions/3.12.10/bin/python")  # the newest >= 3.12
    assert newest.exists()
    (home / ".pyenv").rename(home / "elsewhere")
    env["PYENV_ROOT"] = str(home / "elsewhere")
    assert subprocess.run(["bash", str(SCRIPTS / "find_python.sh")], capture_output=True, text=True, env=env,
                          timeout=30).stdout.strip().endswith("elsewhere/versions/3.12.10/bin/python")
    del env["PYENV_ROOT"]
    missing = subprocess.run(["bash", str(SCRIPTS / "find_python.sh")], capture_output=True, text=True, env=env, timeout=30)
    assert missing.returncode == 1 and "contactplan needs Python >= 3.12" in missing.stderr


def test_env_sh_creates_the_venv_and_lets_pip_show_its_progress(tmp_path):
    log = tmp_path / "pip.log"
    python = _fake_python(tmp_path / "py/python3.12", True, log)
    env = {"HOME": str(tmp_path), "PATH": _bare_path(tmp_path), "PYTHON": str(python), "VENV": str(tmp_path / "venv")}
    done = subprocess.run(["bash", str(SCRIPTS / "env.sh")], capture_output=True, text=True, env=env, timeout=60)
    assert done.returncode == 0, done.stderr
    assert f"creating {tmp_path / 'venv'} with {python}" in done.stdout
    install = [line for line in log.read_text().splitlines() if " -e " in line]
    assert install == [f"pip install --progress-bar on -e {REPO}[test]"]  # no --quiet: a first install shows progress


def test_docs_refer_to_the_shipped_instances_only():
    shipped = REPO / "benchmarks" / "instances" / "pushing_public.json"
    assert len(json.loads(shipped.read_text())["instances"]) == 120
    docs = [REPO / "README.md", *REPO.glob("docs/**/*.md"), *REPO.glob("benchmarks/**/*.md"), *REPO.glob("benchmarks/*.py")]
    offenders = [str(p.relative_to(REPO)) for p in docs if re.search(r"(\.\./|/work/)shared", p.read_text())]
    assert offenders == []
    readme = (REPO / "README.md").read_text()
    batch = readme_batch_command(readme)
    assert "--instances benchmarks/instances/pushing_public.json" in batch


def readme_batch_command(readme: str) -> str:
    """The README's batch example (the one ``contactplan push --instances`` line)."""
    (line,) = [line for line in readme.splitlines() if line.startswith("contactplan push --instances ")]
    return line.split("#")[0].strip()


@pytest.mark.slow
def test_the_readmes_batch_example_runs_as_written(tmp_path):
    """From a folder holding the repository's benchmarks/ (as a clone's root does)."""
    os.symlink(REPO / "benchmarks", tmp_path / "benchmarks")
    argv = readme_batch_command((REPO / "README.md").read_text()).split()[1:]
    done = run(*argv, cwd=tmp_path, timeout=900)
    assert done.returncode == 0, done.stderr
    out = tmp_path / argv[argv.index("--out") + 1]
    summary = json.loads((out / "summary.json").read_text())
    assert summary and all(entry["success"] for entry in summary)
    assert all((out / entry["plan"]).is_file() for entry in summary)


def test_the_wheel_holds_the_package_and_its_data(tmp_path):
    """Built from this checkout (setuptools from the pip cache or the registry)."""
    pip = [sys.executable, "-m", "pip", "wheel", "--no-deps", "--quiet", "-w", str(tmp_path), str(REPO)]
    done = subprocess.run(pip, capture_output=True, text=True, timeout=600)
    if done.returncode != 0 and "Could not find a version that satisfies the requirement setuptools" in done.stderr:
        pytest.skip("no setuptools for the wheel's build")
    assert done.returncode == 0, done.stderr
    (wheel,) = tmp_path.glob("contactplan-*.whl")
    assert wheel.name.startswith(f"contactplan-{contactplan.__version__}-py3-none-any")
    names = set(zipfile.ZipFile(wheel).namelist())
    for needed in ("contactplan/data/sliders.json", "contactplan/cli/__init__.py", "contactplan/cli/__main__.py",
                   "contactplan/isolation.py", "contactplan/logs.py", "contactplan/viz/media.py"):
        assert needed in names
    models = REPO / "src" / "contactplan" / "models"
    shipped = [p.relative_to(REPO / "src").as_posix() for p in models.rglob("*") if p.is_file() and "__pycache__" not in p.parts]
    assert sorted(set(shipped) - names) == []  # every model file (if the package has any) is in the wheel
    metadata = next(n for n in names if n.endswith(".dist-info/METADATA"))
    text = zipfile.ZipFile(wheel).read(metadata).decode()
    assert "Requires-Dist: imageio-ffmpeg" in text and "Requires-Dist: drake" in text
    entry_points = zipfile.ZipFile(wheel).read(metadata.replace("METADATA", "entry_points.txt")).decode()
    assert "contactplan = contactplan.cli:main" in entry_points
