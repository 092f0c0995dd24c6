"""Real demonstration datasets: the GCS planner and the closed loop in Drake, three episodes
per dataset, in both formats, on the local engine and on a local Ray started for the run;
each validated, opened as its users open it, and equal (content hash) across engines and
across a run killed with SIGKILL and started again.

Starts a few centimetres behind the goal (one push) keep each episode at a few seconds."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from contactplan.datagen.generate import generate
from contactplan.datagen.hashing import content_hash
from contactplan.datagen.spec import DatasetSpec, RunOptions
from contactplan.datagen.validate import validate
from test_datagen_support import NEAR_GOAL

pytestmark = pytest.mark.slow

SPEC = dict(sliders=("box",), randomization=NEAR_GOAL)
RANDOMIZE = {"start": {"x": list(NEAR_GOAL.start_x_m), "y": list(NEAR_GOAL.start_y_m), "theta": list(NEAR_GOAL.start_theta_rad)}}


def _make(root: Path, dataset_format: str, engine: str):
    spec = DatasetSpec(format=dataset_format, **SPEC)
    report = generate(spec, RunOptions(episodes=3, workers=2, engine=engine, progress=False), root)
    assert report.complete and report.episodes == 3, report
    return report


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    root = tmp_path_factory.mktemp("datasets")
    return root, {(f, e): _make(root / f"{f}_{e}", f, e) for f in ("zarr", "lerobot") for e in ("local", "ray")}


@pytest.mark.parametrize("dataset_format", ["zarr", "lerobot"])
def test_datasets_are_valid_and_the_same_on_either_engine(made, dataset_format):
    root, reports = made
    local, ray = root / f"{dataset_format}_local", root / f"{dataset_format}_ray"
    for path in (local, ray):
        report = validate(path)
        assert report.ok and report.warnings == [] and report.episodes == 3, report.errors
    assert content_hash(local) == content_hash(ray)
    assert reports[(dataset_format, "local")].steps == reports[(dataset_format, "ray")].steps > 3 * 20


def test_zarr_episodes_reach_their_goals_in_diffusion_policys_layout(made):
    import zarr

    root, _ = made
    group = zarr.open(str(root / "zarr_local"), "r")
    ends = group["meta/episode_ends"][:]
    assert len(ends) == 3 and group["data/img"].shape == (ends[-1], 96, 96, 3)
    assert np.all(group["meta/success"][:]) and np.all(group["meta/final_position_error_m"][:] <= 0.01)
    assert np.all(group["meta/lower_bound"][:] <= group["meta/plan_cost"][:] * (1 + 1e-5))  # up to the solvers' tolerance
    state = group["data/state"][:]
    for start, end in zip(np.concatenate([[0], ends[:-1]]), ends):
        final = state[end - 1]
        assert np.hypot(final[2], final[3]) <= 0.0101 and abs(final[4]) <= np.radians(5.01)
        assert group["data/n_contacts"][start:end].sum() > 0  # the pusher touched the slider
        steps = np.linalg.norm(np.diff(state[start:end, :2], axis=0), axis=1)
        assert steps.max() < 0.05  # at most 0.5 m/s at 10 Hz: frames follow one another
    action = group["data/action"][:]
    assert np.allclose(action[: ends[0] - 1], group["data/pusher_command"][1 : ends[0]])


def test_lerobot_dataset_loads_in_lerobot(made):
    """LeRobot's own LeRobotDataset (in its own environment, see benchmarks/lerobot_load.py)."""
    python = os.environ.get("CONTACTPLAN_LEROBOT_PYTHON", "/work/venvs/lerobot311/bin/python")
    if not Path(python).exists():
        pytest.skip("LeRobot is not installed here (benchmarks/lerobot_env.sh makes its environment; set CONTACTPLAN_LEROBOT_PYTHON)")
    root, _ = made
    script = Path(__file__).parents[1] / "benchmarks" / "lerobot_load.py"
    run = subprocess.run([python, str(script), str(root / "lerobot_local")], capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr[-2000:]
    summary = json.loads(run.stdout.strip().splitlines()[-1])
    assert summary["episodes"] == 3 and summary["frames_checked"] == summary["frames"]


def test_a_run_killed_by_sigkill_resumes_to_the_same_dataset(made, tmp_path):
    root, _ = made
    (tmp_path / "randomize.json").write_text(json.dumps(RANDOMIZE))
    out = tmp_path / "killed"
    command = [str(Path(sys.executable).parent / "contactplan"), "-q", "generate", "--episodes", "3", "--out", str(out),
               "--sliders", "box", "--randomize", str(tmp_path / "randomize.json"), "--workers", "2", "--no-progress"]
    process = subprocess.Popen(command, start_new_session=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    ends = out / "meta/episode_ends/.zarray"
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and process.poll() is None:
        if ends.exists() and json.loads(ends.read_text())["shape"][0] >= 1:
            break
        time.sleep(0.05)
    assert process.poll() is None, "the run ended before it could be killed"
    os.killpg(process.pid, signal.SIGKILL)
    process.wait()
    report = validate(out)
    assert report.ok and 1 <= report.episodes < 3, report.errors
    again = subprocess.run(command, capture_output=True, text=True, timeout=600)
    assert again.returncode == 0, again.stderr[-2000:]
    summary = json.loads(again.stdout.strip().splitlines()[-1])
    assert summary["episodes"] == 3 and summary["new_episodes"] == 3 - report.episodes
    assert validate(out).ok and content_hash(out) == content_hash(root / "zarr_local")
    shutil.rmtree(out)


def test_an_iiwa_dataset_through_the_command_line_opens_as_diffusion_policys_replay_buffer(tmp_path):
    """``contactplan generate --robot iiwa``: the arm executes the pushes in Drake; the zarr
    opens as ReplayBuffer.copy_from_path reads it and every episode ends on its goal."""
    import zarr

    (tmp_path / "randomize.json").write_text(json.dumps(RANDOMIZE))
    out = tmp_path / "iiwa"
    command = [str(Path(sys.executable).parent / "contactplan"), "-q", "generate", "--episodes", "2", "--out", str(out),
               "--robot", "iiwa", "--sliders", "box", "--randomize", str(tmp_path / "randomize.json"), "--workers", "2",
               "--no-progress"]
    run = subprocess.run(command, capture_output=True, text=True, timeout=900)
    assert run.returncode == 0, run.stderr[-2000:]
    summary = json.loads(run.stdout.strip().splitlines()[-1])
    assert summary["episodes"] == 2 and summary["complete"], summary
    assert validate(out).ok
    group = zarr.open(str(out), "r")
    assert group.attrs["contactplan"]["robot"] == "iiwa"
    memory = zarr.MemoryStore()  # ReplayBuffer.copy_from_path: meta and data copied into memory
    for path in ("/meta", "/data/img", "/data/state", "/data/action"):
        zarr.copy_store(source=group.store, dest=memory, source_path=path, dest_path=path)
    root = zarr.group(store=memory)
    ends = root["meta/episode_ends"][:]
    assert ends.dtype == np.int64 and len(ends) == 2
    assert root["data/img"].shape == (ends[-1], 96, 96, 3) and root["data/action"].shape == (ends[-1], 2)
    state = root["data/state"][:]
    for start, end in zip(np.concatenate([[0], ends[:-1]]), ends):
        final = state[end - 1]
        assert np.hypot(final[2], final[3]) <= 0.0101 and abs(final[4]) <= np.radians(5.01)
        assert np.linalg.norm(state[start + 1 : end, :2] - state[start : end - 1, :2], axis=1).max() < 0.05
    assert np.all(root["meta/success"][:])
