"""Datasets without the solver: task draws, recording, rendering, both writers and their
commits, validation, hashing, merging, and runs of the generator on synthetic episodes
(test_datagen_support.fake_execute) — ordering, filtering, crashes, kill and resume."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np
import pytest

from contactplan.cli import main
from contactplan.datagen.formats import create_store, episode_metadata, open_store
from contactplan.datagen.generate import generate
from contactplan.datagen.hashing import content_hash
from contactplan.datagen.manifest import Journal, Manifest, read_manifest, write_manifest
from contactplan.datagen.merge import merge
from contactplan.datagen.record import frame_indices, outline_keypoints
from contactplan.datagen.render import GOAL_RGB, PUSHER_RGB, SLIDER_RGB, TABLE_RGB, TopDownView
from contactplan.datagen.spec import LEGACY_SIM_TIME_STEP_S, DatasetSpec, Randomization, RunOptions
from contactplan.datagen.tasks import draw_task
from contactplan.datagen.validate import validate
from contactplan.errors import InputError
from contactplan.pushing.geometry import standard_slider
from test_datagen_support import NEAR_GOAL, fake_execute, spec as fake_spec


# --- draws -------------------------------------------------------------------------------


def test_draws_are_reproducible_independent_and_follow_the_protocol():
    spec = DatasetSpec(seed=3, sliders=("box", "tee", "triangle"))
    draws = [draw_task(spec, k) for k in range(40)]
    assert draws[17] == draw_task(spec, 17)  # no dependence on order or on other draws
    assert len({d.episode_seed for d in draws}) == 40
    assert draw_task(DatasetSpec(seed=4, sliders=spec.sliders), 17).start != draws[17].start
    assert {d.slider_name for d in draws} == {"box", "tee", "triangle"}
    for d in draws:
        slider = d.slider()
        assert np.all(np.abs(slider.vertices_world(np.array(d.start))) <= 0.3)
        c, s = math.cos(d.start[2]), math.sin(d.start[2])
        p_SP = np.array([[c, s], [-s, c]]) @ (np.array([-0.3, 0.0]) - np.array(d.start[:2]))
        assert slider.distance(p_SP) >= 0.015 + 0.01
        assert d.goal == (0.0, 0.0, 0.0) and d.pusher_start == (-0.3, 0.0)
        assert (d.friction_table, d.friction_pusher, d.mass_kg, d.scale) == (0.5, 0.1, 0.1, 1.0)
    thetas = np.array([d.start[2] for d in draws])
    assert thetas.min() < -1.5 and thetas.max() > 1.5


def test_randomization_ranges_are_drawn_and_bad_files_rejected(tmp_path):
    r = Randomization.from_json({"friction_table": [0.4, 0.6], "mass_kg": [0.05, 0.2], "scale": [0.9, 1.1], "start_offset": [0.01, 0, 0.1]})
    draws = [draw_task(DatasetSpec(sliders=("box",), randomization=r), k) for k in range(20)]
    assert all(0.4 <= d.friction_table <= 0.6 and 0.05 <= d.mass_kg <= 0.2 and 0.9 <= d.scale <= 1.1 for d in draws)
    assert all(abs(d.start_offset[0]) <= 0.01 and d.start_offset[1] == 0 and abs(d.start_offset[2]) <= 0.1 for d in draws)
    assert len({d.scale for d in draws}) == 20
    with pytest.raises(InputError, match="unknown key"):
        Randomization.from_json({"frictoin_table": [0.4, 0.6]})
    with pytest.raises(InputError, match="lo ≤ hi"):
        Randomization.from_json({"mass_kg": [0.2, 0.1]})
    with pytest.raises(InputError, match="start.x"):
        Randomization.from_json({"start": {"x": [-0.5, 0.1]}})
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(InputError, match="cannot read --randomize"):
        Randomization.load(tmp_path / "bad.json")
    with pytest.raises(InputError, match="no start pose"):
        draw_task(DatasetSpec(sliders=("box",), randomization=Randomization(start_x_m=(-0.3, -0.29))), 0)


def test_spec_rejects_bad_values():
    with pytest.raises(InputError, match="unknown slider 'blob'"):
        DatasetSpec(sliders=("box", "blob"))
    with pytest.raises(InputError, match="fps"):
        DatasetSpec(fps=60)
    with pytest.raises(InputError, match="unknown dataset format"):
        DatasetSpec(format="hdf5")
    with pytest.raises(InputError, match="--address needs --engine ray"):
        RunOptions(episodes=3, address="127.0.0.1:6379")
    with pytest.raises(InputError, match="sim_time_step_s"):
        DatasetSpec(sim_time_step_s=0.0)
    with pytest.raises(InputError, match="at most 10 ms"):
        DatasetSpec(sim_time_step_s=0.02)


def test_a_stored_spec_without_a_time_step_keeps_the_step_it_was_simulated_at():
    stored = DatasetSpec().to_json()
    assert DatasetSpec.from_json(stored) == DatasetSpec()
    del stored["sim_time_step_s"]
    assert DatasetSpec.from_json(stored).sim_time_step_s == LEGACY_SIM_TIME_STEP_S == 0.001


# --- recording and rendering --------------------------------------------------------------


def test_keypoints_are_evenly_spaced_on_the_outline():
    box = standard_slider("box")
    assert np.allclose(outline_keypoints(box.outline, 4), box.outline)
    tee = standard_slider("tee")
    points = outline_keypoints(tee.outline, 9)
    assert np.allclose(points[0], tee.outline[0])
    assert all(abs(tee.distance(p)) < 1e-9 for p in points)
    perimeter = float(np.sum(np.linalg.norm(np.roll(tee.outline, -1, 0) - tee.outline, axis=1)))
    box_points = outline_keypoints(box.outline, 16)
    assert np.allclose(np.linalg.norm(np.diff(box_points, axis=0), axis=1), 0.05)  # 0.8 m / 16 on straight runs
    assert perimeter > 0


def test_frames_are_the_samples_nearest_to_multiples_of_the_period():
    t = np.arange(0, 2.0001, 0.025)
    assert np.array_equal(frame_indices(t, 10), np.arange(0, 81, 4))
    index = frame_indices(t, 15)
    assert len(index) == 31 and np.max(np.abs(t[index] - np.arange(31) / 15)) <= 0.0125 + 1e-12


def test_render_draws_table_goal_slider_and_pusher_where_they_are():
    view = TopDownView(size_px=96, extent_m=0.7)
    image = view.render(standard_slider("box"), np.array([0.1, 0.1, 0.0]), np.zeros(3), np.array([-0.2, -0.2]), 0.015)
    assert image.shape == (96, 96, 3) and image.dtype == np.uint8

    def pixel(x, y):
        (u, v), = view.pixels(np.array([x, y]))
        return tuple(image[int(v / view.supersample), int(u / view.supersample)])

    assert pixel(0.1, 0.1) == SLIDER_RGB
    assert pixel(-0.2, -0.2) == PUSHER_RGB
    assert pixel(-0.3, 0.3) == TABLE_RGB
    row = int(view.pixels(np.array([0.0, -0.1]))[0][1] / view.supersample)
    band = image[row - 1:row + 2, 40:56].astype(int).reshape(-1, 3)  # the goal's lower edge, antialiased
    assert np.max(band[:, 1] - band[:, 0]) > 0.5 * (GOAL_RGB[1] - GOAL_RGB[0])
    assert np.array_equal(image, view.render(standard_slider("box"), np.array([0.1, 0.1, 0.0]), np.zeros(3), np.array([-0.2, -0.2]), 0.015))


# --- writers and commits --------------------------------------------------------------------


def _results(spec, ids):
    from contactplan.datagen.episode import EpisodeOptions

    options = EpisodeOptions(spec)
    return [fake_execute((draw_task(spec, k), options, 1)) for k in ids]


def _dataset(root: Path, spec, results) -> object:
    manifest = Manifest(spec.format, spec)
    root.mkdir(parents=True, exist_ok=True)
    write_manifest(root, manifest)
    store = create_store(root, manifest)
    for result in results:
        store.append(episode_metadata(result), result.data)
    return store


def test_an_episodes_video_bytes_do_not_depend_on_what_the_heap_held(tmp_path):
    import ctypes

    from contactplan.datagen.episode import EpisodeOptions
    from contactplan.datagen.formats import video

    if video._MALLOPT is None:
        pytest.skip("the C library is not glibc: no M_PERTURB")
    libc = ctypes.CDLL(None)
    libc.malloc.restype, libc.malloc.argtypes, libc.free.argtypes = ctypes.c_void_p, [ctypes.c_size_t], [ctypes.c_void_p]
    size = 1 << 16  # above glibc's per-thread cache, below its mmap threshold
    for fill_inside in (False, True):
        block = libc.malloc(size)
        ctypes.memset(block, 0x33, size)
        libc.free(block)
        if fill_inside:
            with video.defined_heap():
                block = libc.malloc(size)
        else:
            block = libc.malloc(size)
        content = ctypes.string_at(block, size)
        libc.free(block)
        assert (content == bytes([video.HEAP_FILL ^ 0xFF]) * size) == fill_inside
    spec = fake_spec(format="lerobot", image_size=32)
    options = EpisodeOptions(spec)
    episodes = [fake_execute((draw_task(spec, k), options, 1)).data.img for k in (0, 1, 2)]
    clean = [video.encode_mp4(frames, spec.fps) for frames in episodes]
    rng = np.random.default_rng(0)
    for k in rng.integers(0, 3, 45):  # encodes between reads of other videos, as a writer and its checks do
        assert video.encode_mp4(episodes[k], spec.fps) == clean[k]
        (tmp_path / "x.mp4").write_bytes(clean[(k + 1) % 3])
        video.video_info(tmp_path / "x.mp4")
        video.decode_mp4(tmp_path / "x.mp4")


class Killed(BaseException):
    """The process 'dies' here: nothing after this point happens."""


def _kill_at(monkeypatch, n: int) -> None:
    """Make the n-th os.replace from now on (every committed file write) kill the writer."""
    real, count = os.replace, [0]

    def replace(src, dst):
        count[0] += 1
        if count[0] == n:
            raise Killed()
        return real(src, dst)

    monkeypatch.setattr(os, "replace", replace)


@pytest.mark.parametrize("dataset_format", ["zarr", "lerobot"])
def test_a_write_killed_at_any_file_leaves_a_valid_dataset_and_resumes_to_the_same_one(tmp_path, monkeypatch, dataset_format):
    import shutil

    spec = fake_spec(format=dataset_format, image_size=32)
    results = _results(spec, [0, 2, 4])
    reference = content_hash(_dataset(tmp_path / "reference", spec, results).root)
    _dataset(tmp_path / "one", spec, results[:1])
    writes, real = [], os.replace
    monkeypatch.setattr(os, "replace", lambda src, dst: (writes.append(dst), real(src, dst))[1])
    shutil.copytree(tmp_path / "one", tmp_path / "count")
    open_store(tmp_path / "count", Manifest(dataset_format, spec), "r+").append(episode_metadata(results[1]), results[1].data)
    monkeypatch.setattr(os, "replace", real)
    assert len(writes) > 3
    for n in range(1, len(writes) + 1):
        root = tmp_path / f"killed_{n}"
        shutil.copytree(tmp_path / "one", root)
        store = open_store(root, Manifest(dataset_format, spec), "r+")
        _kill_at(monkeypatch, n)
        with pytest.raises(Killed):
            store.append(episode_metadata(results[1]), results[1].data)
        monkeypatch.setattr(os, "replace", real)
        report = validate(root)
        assert report.ok, (n, writes[n - 1], report.errors)
        assert report.episodes == 1  # the commit is the append's last write
        store = open_store(root, Manifest(dataset_format, spec), "r+")
        for result in results[store.num_episodes:]:
            store.append(episode_metadata(result), result.data)
        assert content_hash(root) == reference, (n, writes[n - 1])
        shutil.rmtree(root)


def test_zarr_opens_as_diffusion_policys_replay_buffer_reads_it(tmp_path):
    import numcodecs
    import zarr

    spec = fake_spec(format="zarr")
    results = _results(spec, [0, 1, 2])
    _dataset(tmp_path / "ds", spec, results)
    # ReplayBuffer.copy_from_path: zarr.open(path, "r"), copy meta and data into an in-memory store
    group = zarr.open(str(tmp_path / "ds"), "r")
    memory = zarr.MemoryStore()
    zarr.copy_store(source=group.store, dest=memory, source_path="/meta", dest_path="/meta")
    zarr.copy_store(source=group.store, dest=memory, source_path="/data/img", dest_path="/data/img")
    root = zarr.group(store=memory)
    ends = root["meta"]["episode_ends"][:]
    assert ends.dtype == np.int64 and list(np.diff(np.concatenate([[0], ends]))) == [r.data.length for r in results]
    for key, value in group["data"].items():
        assert value[: ends[-1]].shape[0] == ends[-1]
    assert root["data/img"].shape == (ends[-1], 96, 96, 3) and root["data/img"].dtype == np.uint8
    assert group["data/state"].shape == (ends[-1], 5) and group["data/action"].shape == (ends[-1], 2)
    assert isinstance(group["data/img"].compressor, numcodecs.Blosc)
    first = results[0].data
    assert np.array_equal(root["data/img"][: first.length], first.img)
    assert np.array_equal(group["data/state"][: first.length], first.state)
    assert group.attrs["contactplan"]["zarr_format"] == 2 and json.loads((tmp_path / "ds/.zgroup").read_text())["zarr_format"] == 2
    assert list(group["meta/episode_id"][:]) == [0, 1, 2] and list(group["meta/slider"][:]) == [r.task.slider_name for r in results]


@pytest.mark.parametrize("dataset_format", ["zarr", "lerobot"])
def test_validation_finds_damage(tmp_path, dataset_format):
    spec = fake_spec(format=dataset_format)
    root = tmp_path / "ds"
    _dataset(root, spec, _results(spec, [0, 1]))
    assert validate(root).ok and validate(root).episodes == 2
    if dataset_format == "zarr":
        import zarr

        group = zarr.open(str(root), "r+")
        group["data/keypoint"][3] = group["data/keypoint"][3] + 0.01
        assert any("keypoints" in e for e in validate(root).errors)
        group["meta/episode_ends"][1] = group["meta/episode_ends"][0]
        assert any("strictly increasing" in e for e in validate(root).errors)
    else:
        video = root / "videos/observation.image/chunk-000/file-001.mp4"
        video.write_bytes(video.read_bytes()[:200])
        assert any("episode 1" in e for e in validate(root).errors)
        video.unlink()
        assert any("missing" in e for e in validate(root).errors)
        info = json.loads((root / "meta/info.json").read_text())
        (root / "meta/info.json").write_text(json.dumps({**info, "fps": 30}))
        assert any("fps" in e for e in validate(root).errors)
    with pytest.raises(InputError, match="no contactplan dataset"):
        validate(tmp_path)


def test_merge_concatenates_shards_and_refuses_mismatches(tmp_path):
    a, b = fake_spec(format="lerobot", seed=1), fake_spec(format="lerobot", seed=2)
    _dataset(tmp_path / "a", a, _results(a, [0, 1]))
    _dataset(tmp_path / "b", b, _results(b, [0]))
    summary = merge(tmp_path / "m", [tmp_path / "a", tmp_path / "b"])
    assert summary["episodes"] == 3
    report = validate(tmp_path / "m")
    assert report.ok, report.errors
    merged = open_store(tmp_path / "m", read_manifest(tmp_path / "m"), "r")
    assert [int(m["episode_seed"]) for m in merged.metadata()] == [draw_task(a, 0).episode_seed, draw_task(a, 1).episode_seed, draw_task(b, 0).episode_seed]
    assert (tmp_path / "m/videos/observation.image/chunk-000/file-002.mp4").read_bytes() == (tmp_path / "b/videos/observation.image/chunk-000/file-000.mp4").read_bytes()
    with pytest.raises(InputError, match="not empty"):
        merge(tmp_path / "m", [tmp_path / "a"])
    with pytest.raises(InputError, match="twice"):
        merge(tmp_path / "m2", [tmp_path / "a", tmp_path / "a"])
    c = fake_spec(format="lerobot", seed=3, image_size=64)
    _dataset(tmp_path / "c", c, _results(c, [0]))
    with pytest.raises(InputError, match="other settings"):
        merge(tmp_path / "m3", [tmp_path / "a", tmp_path / "c"])
    assert not (tmp_path / "m2").exists() and not (tmp_path / "m3").exists()
    z1, z2 = fake_spec(seed=1), fake_spec(seed=2)
    first, second = _results(z1, [0, 1]), _results(z2, [2])
    _dataset(tmp_path / "z1", z1, first)
    _dataset(tmp_path / "z2", z2, second)
    assert merge(tmp_path / "zm", [tmp_path / "z1", tmp_path / "z2"])["steps"] == sum(r.data.length for r in first + second)
    assert validate(tmp_path / "zm").ok
    zm = open_store(tmp_path / "zm", read_manifest(tmp_path / "zm"), "r")
    assert np.array_equal(zm.episode(2).img, second[0].data.img) and np.array_equal(zm.episode(0).state, first[0].data.state)


# --- the generator on synthetic episodes ----------------------------------------------------


def _generate(root, spec, episodes=6, workers=2, **kwargs):
    return generate(spec, RunOptions(episodes=episodes, workers=workers, progress=False, **kwargs), root, work=fake_execute)


def test_generation_keeps_the_first_successful_draws_in_order_and_survives_crashes(tmp_path):
    report = _generate(tmp_path / "ds", fake_spec())
    assert report.complete and report.episodes == 6 and report.draws == 9
    assert report.failures == {"off_goal": 2, "crashed": 1}
    entries = Journal(tmp_path / "ds").entries()
    assert [k for k, e in sorted(entries.items()) if e["kept"]] == [0, 1, 2, 4, 5, 8]
    assert entries[1]["attempts"] == 2 and entries[6]["status"] == "crashed" and entries[6]["attempts"] == 2
    store = open_store(tmp_path / "ds", Manifest("zarr", fake_spec()), "r")
    assert [int(m["episode_id"]) for m in store.metadata()] == [0, 1, 2, 4, 5, 8]
    assert validate(tmp_path / "ds").ok
    kept = _generate(tmp_path / "keep", fake_spec(keep_failures=True), episodes=5)
    assert kept.episodes == 5 and [bool(m["success"]) for m in open_store(tmp_path / "keep", Manifest("zarr", fake_spec(keep_failures=True)), "r").metadata()] == [True, True, True, False, True]


def test_a_killed_run_resumes_to_the_same_dataset(tmp_path, monkeypatch):
    spec = fake_spec(format="lerobot", image_size=32)
    _generate(tmp_path / "whole", spec, episodes=5)
    reference = content_hash(tmp_path / "whole")
    _kill_at(monkeypatch, 16)  # in the middle of the third episode's commit, others staged or running
    with pytest.raises(Killed):
        _generate(tmp_path / "killed", spec, episodes=5)
    monkeypatch.undo()
    assert validate(tmp_path / "killed").ok and validate(tmp_path / "killed").episodes == 2
    again = _generate(tmp_path / "killed", spec, episodes=4)
    assert again.episodes == 4
    final = _generate(tmp_path / "killed", spec, episodes=5)
    assert final.episodes == 5 and final.new_episodes == 1 and content_hash(tmp_path / "killed") == reference
    _generate(tmp_path / "one_worker", spec, episodes=5, workers=1)
    assert content_hash(tmp_path / "one_worker") == reference


def test_a_run_killed_while_writing_its_manifest_starts_again(tmp_path, monkeypatch):
    spec = fake_spec()
    _generate(tmp_path / "whole", spec, episodes=2)
    _kill_at(monkeypatch, 1)  # the manifest's rename, the run's first write
    with pytest.raises(Killed):
        _generate(tmp_path / "killed", spec, episodes=2)
    monkeypatch.undo()
    assert read_manifest(tmp_path / "killed") is None and any((tmp_path / "killed/.contactplan").glob("*.partial"))
    assert _generate(tmp_path / "killed", spec, episodes=2).episodes == 2
    assert content_hash(tmp_path / "killed") == content_hash(tmp_path / "whole")
    assert not list((tmp_path / "killed").rglob("*.partial"))
    (tmp_path / "other").mkdir()
    (tmp_path / "other/.contactplan").mkdir()
    (tmp_path / "other/.contactplan/notes.txt").write_text("not ours")
    with pytest.raises(InputError, match="holds no contactplan dataset"):
        _generate(tmp_path / "other", spec, episodes=1)


def test_cli_refuses_bad_input_with_one_line_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "new"
    assert main(["generate", "--episodes", "3", "--out", str(out), "--sliders", "box,blob"]) == 2
    assert "unknown slider 'blob'" in capsys.readouterr().err and not out.exists()
    assert main(["generate", "--episodes", "3", "--out", str(out), "--sim-step-ms", "25"]) == 2
    assert "at most 10 ms" in capsys.readouterr().err and not out.exists()
    assert main(["generate", "--episodes", "3", "--out", str(out), "--engine", "ray", "--address", "127.0.0.1:9"]) == 2
    err = capsys.readouterr().err
    assert "cannot reach the Ray cluster" in err and len(err.strip().splitlines()) == 1 and not out.exists()
    other = tmp_path / "other"
    _generate(other, fake_spec(), episodes=1)
    before = sorted(str(p) for p in other.rglob("*"))
    assert main(["generate", "--episodes", "3", "--out", str(other), "--sliders", "tee"]) == 2
    assert "holds another dataset" in capsys.readouterr().err
    assert sorted(str(p) for p in other.rglob("*")) == before
    assert main(["generate", "--episodes", "3", "--out", str(other), "--resume", "--sliders", "tee"]) == 2
    assert "--resume: sliders differ" in capsys.readouterr().err
    from contactplan.cli import build_parser
    from contactplan.cli.generate import _spec

    resumed = _spec(build_parser().parse_args(["generate", "--episodes", "9", "--out", str(other), "--resume", "--sliders", "box,tee"]))
    assert resumed == fake_spec()  # the stored settings, the randomize file included
    (tmp_path / "junk").mkdir()
    (tmp_path / "junk/notes.txt").write_text("mine")
    assert main(["generate", "--episodes", "3", "--out", str(tmp_path / "junk")]) == 2
    assert "holds no contactplan dataset" in capsys.readouterr().err
    assert main(["generate", "--episodes", "3", "--out", str(tmp_path / "none"), "--resume"]) == 2
    assert main(["dataset", "validate", str(tmp_path / "junk")]) == 2


def test_cli_validates_previews_and_hashes(tmp_path, capsys):
    _generate(tmp_path / "ds", fake_spec(), episodes=3)
    assert main(["dataset", "validate", str(tmp_path / "ds")]) == 0
    assert json.loads(capsys.readouterr().out)["valid"] is True
    assert main(["dataset", "preview", str(tmp_path / "ds"), "--out", str(tmp_path / "p.png")]) == 0
    capsys.readouterr()
    assert (tmp_path / "p.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["dataset", "hash", str(tmp_path / "ds")]) == 0
    assert json.loads(capsys.readouterr().out)["content_hash"] == content_hash(tmp_path / "ds")


def test_image_statistics_are_numpys_order_statistics():
    from contactplan.datagen.formats.lerobot_stats import QUANTILES, StatsAggregate, feature_stats

    rng = np.random.default_rng(1)
    images = rng.integers(0, 256, (7, 16, 16, 3)).astype(np.uint8)
    images[:, :6] = 200
    stats, flat = feature_stats(images, image=True), images.reshape(-1, 3) / 255.0
    for key, q in QUANTILES.items():
        assert np.allclose(stats[key].ravel(), np.quantile(flat, q, axis=0), atol=1e-12)
    assert np.allclose(stats["mean"].ravel(), flat.mean(0)) and np.allclose(stats["std"].ravel(), flat.std(0))
    both = StatsAggregate()
    both.add({"image": feature_stats(images[:3], image=True)})
    both.add({"image": feature_stats(images[3:], image=True)})
    total = both.result()["image"]
    assert total["count"][0] == 7 and np.allclose(total["mean"].ravel(), flat.mean(0)) and np.allclose(total["std"].ravel(), flat.std(0))
