"""MP4 (H.264) encoding and decoding of an episode's images with PyAV.

Frames are encoded by libx264 (bundled in PyAV's wheels) in yuv420p at the recording
rate, frame k at presentation time k / fps, one thread and a group of pictures of
``GOP`` frames (short groups make LeRobot's random access cheap).

The bytes are a function of the frames alone, so that the same episode gives the same
file in any process: one encoder thread, and the encode runs with every heap block it
allocates filled with a fixed byte (glibc's ``mallopt(M_PERTURB)``, see
:func:`defined_heap`). libx264 reads memory it has not written (past the rows of the
frames it is given); with the heap as it happens to be, the same frames give another file
on a few encodes in a long-running process (benchmarks/RESULTS.md). Where the C library has no
``M_PERTURB`` (not glibc) the encode runs as it is and that guarantee does not hold.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import io
import threading
from contextlib import contextmanager
from fractions import Fraction
from pathlib import Path

import numpy as np

CODEC = "libx264"
PIX_FMT = "yuv420p"
GOP = 2
CRF = 18
M_PERTURB = -6
"""glibc's ``mallopt`` parameter: the byte blocks are filled with when allocated and freed."""
HEAP_FILL = 0x5A

_heap_lock = threading.Lock()


def _mallopt():
    """glibc's ``mallopt``, or None where the C library is not glibc."""
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or None)
        if not hasattr(libc, "gnu_get_libc_version"):
            return None
        return libc.mallopt
    except OSError:
        return None


_MALLOPT = _mallopt()


@contextmanager
def defined_heap():
    """While open (one holder at a time), every heap block handed out or freed by glibc
    above its per-thread cache size is filled with a fixed byte, so code that reads
    memory it never wrote reads the same bytes in any process; a no-op without glibc."""
    with _heap_lock:
        if _MALLOPT is None or not _MALLOPT(M_PERTURB, HEAP_FILL):
            yield
            return
        try:
            yield
        finally:
            _MALLOPT(M_PERTURB, 0)


def encode_mp4(frames: np.ndarray, fps: int) -> bytes:
    """The MP4 file of ``frames`` ((T, H, W, 3) uint8 RGB, H and W even) at ``fps``."""
    import av

    buffer = io.BytesIO()
    with defined_heap(), av.open(buffer, mode="w", format="mp4") as container:
        stream = container.add_stream(CODEC, rate=fps, options={"crf": str(CRF), "g": str(GOP), "threads": "1", "bf": "0"})
        stream.codec_context.width, stream.codec_context.height = int(frames.shape[2]), int(frames.shape[1])
        stream.codec_context.pix_fmt = PIX_FMT
        stream.codec_context.time_base = Fraction(1, fps)
        for k, image in enumerate(frames):
            frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(image), format="rgb24")
            frame.pts = k
            frame.time_base = Fraction(1, fps)
            for packet in stream.encode(frame):
                container.mux(packet)
        for packet in stream.encode():
            container.mux(packet)
    return buffer.getvalue()


def decode_mp4(path: Path | str) -> tuple[np.ndarray, np.ndarray]:
    """((T, H, W, 3) uint8 RGB frames, (T,) presentation times in s) of an MP4 file."""
    import av

    frames, times = [], []
    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        for frame in container.decode(stream):
            frames.append(frame.to_ndarray(format="rgb24"))
            times.append(float(frame.pts * stream.time_base))
    if not frames:
        return np.zeros((0, 0, 0, 3), dtype=np.uint8), np.zeros(0)
    return np.stack(frames), np.asarray(times)


def video_info(path: Path | str) -> dict:
    """The ``info`` entry LeRobot keeps for a video feature."""
    import av

    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        return {
            "video.height": int(stream.codec_context.height),
            "video.width": int(stream.codec_context.width),
            "video.codec": stream.codec_context.codec.canonical_name,
            "video.pix_fmt": stream.codec_context.pix_fmt,
            "video.is_depth_map": False,
            "video.fps": int(round(float(stream.average_rate.numerator) / stream.average_rate.denominator)),
            "video.channels": 3,
            "has_audio": False,
        }
