"""MP4 (H.264) encoding and decoding of an episode's images with PyAV.

Frames are encoded by libx264 (bundled in PyAV's wheels) in yuv420p at the recording
rate, frame k at presentation time k / fps, one thread and a group of pictures of
``GOP`` frames (short groups make LeRobot's random access cheap). One thread makes the
bytes a function of the frames alone: the same episode gives the same file.
"""

from __future__ import annotations

import io
from fractions import Fraction
from pathlib import Path

import numpy as np

CODEC = "libx264"
PIX_FMT = "yuv420p"
GOP = 2
CRF = 18


def encode_mp4(frames: np.ndarray, fps: int) -> bytes:
    """The MP4 file of ``frames`` ((T, H, W, 3) uint8 RGB, H and W even) at ``fps``."""
    import av

    buffer = io.BytesIO()
    with av.open(buffer, mode="w", format="mp4") as container:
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
