"""Reading and writing video files with PyAV: frames as BGR arrays, audio as floats.

Times are seconds from the first video frame, taken from the container's
timestamps (not frame index / nominal rate), so variable-rate files and
audio that starts late stay aligned.
"""

from __future__ import annotations

from fractions import Fraction
from pathlib import Path
from typing import Iterator

import av
import numpy as np

from motorlab.errors import BadInput

# Codecs this PyAV build can write (checked on the project's machines).
VIDEO_CODEC = "libx264"
AUDIO_CODEC = "pcm_s16le"
CONTAINER_SUFFIXES = (".mkv", ".mov", ".avi", ".mp4")


def rate_fraction(fps: float) -> Fraction:
    """23.976 -> 24000/1001, 29.97 -> 30000/1001, other rates as small fractions."""
    for base in (24, 30, 60, 120, 240):
        ntsc = Fraction(base * 1000, 1001)
        if abs(float(ntsc) - fps) < 5e-4:
            return ntsc
    return Fraction(fps).limit_denominator(1001)


class VideoWriter:
    """Write BGR frames and (optionally) one mono audio track to a file."""

    def __init__(self, path: Path, width: int, height: int, fps: float, sample_rate: int | None = None, crf: int = 16):
        self.path = Path(path)
        self.rate = rate_fraction(fps)
        self._c = av.open(str(self.path), mode="w")
        self._v = self._c.add_stream(VIDEO_CODEC, rate=self.rate)
        self._v.width, self._v.height = width, height
        self._v.pix_fmt = "yuv420p"
        self._v.options = {"crf": str(crf), "preset": "veryfast"}
        self._a = None
        if sample_rate:
            self._a = self._c.add_stream(AUDIO_CODEC, rate=sample_rate, layout="mono")
            self._sr = sample_rate

    def write_frame(self, bgr: np.ndarray) -> None:
        frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(bgr), format="bgr24")
        for packet in self._v.encode(frame):
            self._c.mux(packet)

    def write_audio(self, samples: np.ndarray, chunk: int = 4096) -> None:
        """Mono float samples in [-1, 1], starting at t = 0."""
        if self._a is None:
            raise RuntimeError("VideoWriter was opened without an audio track")
        pcm = (np.clip(samples, -1.0, 1.0) * 32767.0).astype(np.int16)
        for start in range(0, pcm.size, chunk):
            block = pcm[start : start + chunk][None, :]
            frame = av.AudioFrame.from_ndarray(block, format="s16", layout="mono")
            frame.sample_rate = self._sr
            frame.pts = start
            frame.time_base = Fraction(1, self._sr)
            for packet in self._a.encode(frame):
                self._c.mux(packet)

    def close(self) -> None:
        for packet in self._v.encode():
            self._c.mux(packet)
        if self._a is not None:
            for packet in self._a.encode():
                self._c.mux(packet)
        self._c.close()

    def __enter__(self) -> "VideoWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _open(path: Path):
    path = Path(path)
    if path.is_dir():
        raise BadInput(f"{path}: is a directory; give a video file (anything FFmpeg reads)")
    if not path.is_file():
        raise BadInput(f"{path}: no such video file")
    try:
        return av.open(str(path))
    except (av.error.FFmpegError, OSError) as exc:
        raise BadInput(f"{path}: not a video file PyAV/FFmpeg can read ({exc})") from None


def video_info(path: Path) -> dict:
    """fps (float), frame size and duration of the first video stream."""
    with _open(path) as c:
        if not c.streams.video:
            raise BadInput(f"{path}: has no video stream")
        v = c.streams.video[0]
        rate = v.average_rate or v.guessed_rate
        if not rate:
            raise BadInput(f"{path}: the video stream declares no frame rate")
        return {
            "fps": float(rate),
            "width": v.codec_context.width,
            "height": v.codec_context.height,
            "has_audio": bool(c.streams.audio),
        }


def iter_frames(path: Path) -> Iterator[tuple[float, np.ndarray]]:
    """Yield (t seconds from the first frame, BGR uint8 array) for every frame."""
    with _open(path) as c:
        if not c.streams.video:
            raise BadInput(f"{path}: has no video stream")
        v = c.streams.video[0]
        v.thread_type = "AUTO"
        t_first = None
        for k, frame in enumerate(c.decode(v)):
            t = frame.time if frame.time is not None else k / float(v.average_rate)
            if t_first is None:
                t_first = t
            yield t - t_first, frame.to_ndarray(format="bgr24")


def first_video_time(path: Path) -> float:
    with _open(path) as c:
        for frame in c.decode(c.streams.video[0]):
            return float(frame.time or 0.0)
    return 0.0


def read_audio(path: Path) -> tuple[np.ndarray, int, float]:
    """(mono float samples, sample rate, time of the first sample on the video's clock).

    The offset is relative to the first video frame, so a shot at sample i
    was heard at ``offset + i / rate`` seconds on the same clock as the frames.
    """
    t_video0 = first_video_time(path)
    with _open(path) as c:
        if not c.streams.audio:
            raise BadInput(f"{path}: has no audio track, so shots cannot be detected; pass --shots T1,T2,... (seconds from the first frame) instead")
        a = c.streams.audio[0]
        rate = a.codec_context.sample_rate or a.rate
        chunks, t_audio0 = [], None
        for frame in c.decode(a):
            if t_audio0 is None:
                t_audio0 = float(frame.time or 0.0)
            x = frame.to_ndarray().astype(np.float64)
            if frame.format.name.startswith("s16"):
                x /= 32768.0
            elif frame.format.name.startswith("s32"):
                x /= 2147483648.0
            if frame.format.is_planar:
                x = x.mean(axis=0)
            else:
                n_ch = len(frame.layout.channels)
                x = x.reshape(-1, n_ch).mean(axis=1)
            chunks.append(x)
    if not chunks:
        raise BadInput(f"{path}: the audio track holds no samples")
    return np.concatenate(chunks), int(rate), (t_audio0 or 0.0) - t_video0
