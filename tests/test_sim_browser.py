"""The recording ``contactplan simulate`` writes (sim.html) opened in a real headless Chromium.

Chromium is Debian's ``chromium`` package (``.ci/run`` installs it); without it the test is
skipped, saying so. The page must load without a JavaScript error and show the scene: the
screenshot holds the slider's blue and the finger's orange.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess

import numpy as np
import pytest

from contactplan.cli import main

from handmade_plans import knot, plan_document, push_knots

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


def _screenshot(html, png, profile) -> str:
    """Load ``html`` in headless Chromium, save a screenshot, return its log (console messages included).

    The screenshot is taken in real time (``--timeout``), not virtual time: with a WebGL page that
    animates continuously, ``--virtual-time-budget`` sometimes never expires and Chromium hangs
    (about 1 run in 10 here). A launch that still hangs is retried in a fresh profile, twice.
    """
    command = [
        CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
        "--disable-component-update", "--disable-sync", "--enable-unsafe-swiftshader",
        "--enable-logging=stderr", "--v=0", "--window-size=1280,800", "--timeout=4000",
        f"--screenshot={png}", html.as_uri(),
    ]
    for attempt in range(3):
        try:
            done = subprocess.run([*command, f"--user-data-dir={profile}-{attempt}"], capture_output=True, text=True, timeout=60)
        except subprocess.TimeoutExpired:
            continue
        assert done.returncode == 0, done.stderr[-2000:]
        return done.stderr
    pytest.fail("headless Chromium hung on three launches of 60 s")


def _blue(image: np.ndarray) -> float:
    r, g, b = (image[..., k].astype(int) for k in range(3))
    return float(np.mean((b > r + 80) & (b > g + 40)))


def _orange(image: np.ndarray) -> float:
    r, g, b = (image[..., k].astype(int) for k in range(3))
    return float(np.mean((r > g + 50) & (g > b + 30)))


@pytest.mark.skipif(CHROMIUM is None, reason="Debian's chromium is not installed (apt-get install chromium; .ci/run does it)")
def test_the_recording_plays_in_headless_chromium(tmp_path, capsys):
    from PIL import Image

    document = plan_document([knot(0.0, [0.0, 0.0, 0.0], (-0.2, 0.0)), *push_knots(0.0, 0.0, 0.3, steps=2, t0=1.0)])
    plan = tmp_path / "plan.json"
    plan.write_text(json.dumps(document))
    assert main(["-q", "simulate", str(plan), "--robot", "finger", "--out", str(tmp_path)]) == 0
    capsys.readouterr()
    html = tmp_path / "sim.html"
    assert html.stat().st_size > 100_000
    log = _screenshot(html, tmp_path / "shot.png", tmp_path / "profile")
    console = [line for line in log.splitlines() if "CONSOLE" in line and "GL Driver Message" not in line]
    errors = [line for line in console if re.search(r"Uncaught|Error|Failed", line)]
    assert errors == [], errors
    image = np.asarray(Image.open(tmp_path / "shot.png"))
    assert image.shape[:2] == (800, 1280)
    assert _blue(image) > 1e-3  # the slider
    assert _orange(image) > 5e-5  # the finger
