"""Figures and animations of pushing plans, on a hand-made plan."""

from __future__ import annotations


import numpy as np
import pytest
from PIL import Image

from contactplan.errors import InputError
from contactplan.viz.pushing import _parse, _state_at, animate_plan, write_media

HALF = 0.1  # 0.2 m square
RADIUS = 0.015
F_MAX = 0.4905


def _knot(t: float, mode: str, slider, pusher, force=(0.0, 0.0), face=None) -> dict:
    return {
        "t": t,
        "mode": mode,
        "slider": list(slider),
        "pusher": list(pusher),
        "force": list(force),
        "contact_face": face,
    }


def _square_push_plan() -> dict:
    """Free approach to the -x face (with a zero-length interval), then three pushes along +x."""
    square = [[-HALF, -HALF], [HALF, -HALF], [HALF, HALF], [-HALF, HALF]]
    contact_x = -HALF - RADIUS
    knots = [
        _knot(0.0, "free_a_r2", (0.0, 0.0, 0.0), (-0.3, 0.2)),
        _knot(1.0, "free_a_r2", (0.0, 0.0, 0.0), (-0.3, 0.0)),
        _knot(2.0, "free_a_r2", (0.0, 0.0, 0.0), (contact_x, 0.0)),
    ]
    for i, x in enumerate([0.0, 0.1, 0.2]):
        knots.append(_knot(2.0 + i, "face_3", (x, 0.0, 0.0), (x + contact_x, 0.0), (F_MAX, 0.0), face=3))
    knots.append(_knot(5.0, "face_3", (0.3, 0.0, 0.0), (0.3 + contact_x, 0.0), face=3))
    return {
        "format": "contactplan.pushing.plan/1",
        "slider": {"name": "box", "vertices": square, "parts": [square]},
        "mass": 0.1,
        "pusher_radius": RADIUS,
        "friction": {"table": 0.5, "pusher": 0.1},
        "limit_surface": {"f_max": F_MAX, "tau_max": 0.0375},
        "start": [0.0, 0.0, 0.0],
        "goal": [0.3, 0.0, 0.0],
        "pusher_start": [-0.3, 0.2],
        "pusher_goal": [0.3 + contact_x, 0.0],
        "lower_bound": 1.23,
        "cost": 1.30,
        "gap": (1.30 - 1.23) / 1.23,
        "modes": ["free_a_r2", "face_3"],
        "knots": knots,
        "stats": {},
    }


def test_write_media_png_and_gif(tmp_path):
    media = write_media(_square_push_plan(), tmp_path)

    assert media["png"] == tmp_path / "plan.png"
    assert media["png"].stat().st_size > 10_000
    with Image.open(media["png"]) as png:
        png.verify()
    with Image.open(media["gif"]) as gif:
        assert gif.format == "GIF"
        assert gif.n_frames > 10
    assert media["mp4"].stat().st_size > 1000  # the imageio-ffmpeg wheel's ffmpeg: no system ffmpeg needed


def test_pusher_sticks_in_slider_frame_while_pushing():
    traj = _parse(_square_push_plan())
    for time in np.linspace(2.0, 5.0, 7):
        pose, pusher, k = _state_at(traj, time)
        assert traj.contact[k]
        np.testing.assert_allclose(pusher - pose[:2], [-HALF - RADIUS, 0.0], atol=1e-12)
    # The zero-length interval at t = 2 is skipped: the push starts at t = 2.
    assert _state_at(traj, 2.0)[2] == 3


def test_animation_rejects_unknown_suffix_and_missing_ffmpeg(tmp_path, monkeypatch):
    plan = _square_push_plan()
    with pytest.raises(InputError, match=r"\.gif or \.mp4"):
        animate_plan(plan, tmp_path / "plan.avi")
    monkeypatch.setenv("IMAGEIO_FFMPEG_EXE", str(tmp_path / "no-ffmpeg-here"))
    with pytest.raises(RuntimeError, match="ffmpeg"):
        animate_plan(plan, tmp_path / "plan.mp4")
    assert list(tmp_path.iterdir()) == []


def test_without_ffmpeg_the_media_are_the_png_and_the_gif(tmp_path, monkeypatch, caplog):
    monkeypatch.setenv("IMAGEIO_FFMPEG_EXE", str(tmp_path / "no-ffmpeg-here"))
    media = write_media(_square_push_plan(), tmp_path / "out")
    assert sorted(media) == ["gif", "png"] and sorted(p.name for p in (tmp_path / "out").iterdir()) == ["plan.gif", "plan.png"]
    assert "writing plan.gif only" in caplog.text
