"""A replay rendered headless to an mp4 or gif file.

The camera follows the core at a distance chosen from the robot's own extent, so a small
robot fills the frame as well as a long one. Each frame shows the time and remaining
charge, and a top-down map in a corner: the path the core has travelled so far (its
trail), where it is now, and a scale bar in centimetres. The map is drawn from the core's
positions, not from the camera's perspective, so its scale holds everywhere on it.
"""

from __future__ import annotations

import contextlib
import errno
import struct
import subprocess
import tempfile
from collections.abc import Sequence
from fractions import Fraction
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from revolt.body import Body
from revolt.body.robogen import links
from revolt.errors import ConfigError, UsageError
from revolt.measures import Measures
from revolt.replay.files import check_parent
from revolt.replay.trajectory import Tally
from revolt.sim import Camera, ControlState, Frame, Scene

__all__ = [
    "VIDEO_FORMATS",
    "VideoRecorder",
    "camera_distance",
    "mp4_problem",
    "robot_extent",
    "scale_bar",
]

#: Video file types :class:`VideoRecorder` writes.
VIDEO_FORMATS = (".mp4", ".gif")
#: The camera's distance without a robot's extent (m), as before the framing.
DEFAULT_DISTANCE = 0.8
# Margin around the robot's link frames (m): half a module on every side.
_MODULE_MARGIN = 0.045


def robot_extent(body: Body) -> float:
    """The robot's largest horizontal span (m) with every joint at zero: the distance
    between its farthest link frames, plus half a module at each end."""
    points = np.array([link.frame[:2] for link in links(body)])
    span = float(np.ptp(points, axis=0).max()) if len(points) > 1 else 0.0
    return span + 2 * _MODULE_MARGIN


def camera_distance(extent: float) -> float:
    """How far the camera stands from the core for a robot ``extent`` m long: the frame
    (60 degree field of view, 4:3) is then about 2.8 extents wide at the core, so a robot
    that reaches out a whole extent to one side of its core stays in view."""
    return max(0.35, 1.8 * extent)


def scale_bar(metres: float) -> float:
    """The longest round length (1, 2 or 5 times a power of ten, in m) within ``metres``."""
    exponent = np.floor(np.log10(metres))
    for step in (5.0, 2.0, 1.0):
        length = float(step * 10.0**exponent)
        if length <= metres:
            return length
    return float(10.0**exponent)


class VideoRecorder:
    """Renders the run headless (the engine's software renderer) to an mp4 or gif file.

    A frame is taken every ``1 / fps`` s of simulated time, so the video plays in real
    time; the camera follows the core from :func:`camera_distance` of ``extent`` (the
    robot's span, :func:`robot_extent`; without it from ``distance``), and each frame
    shows the time, the remaining charge and the map of the trail with its scale bar.
    Rendering only reads the scene, so the physics and the measures stay the same.
    """

    def __init__(
        self,
        path: str | Path,
        capacity: float,
        fps: float = 10.0,
        size: tuple[int, int] = (320, 240),
        distance: float | None = None,
        extent: float | None = None,
    ) -> None:
        self.path = Path(path)
        suffix = self.path.suffix.lower()
        if suffix not in VIDEO_FORMATS:
            raise UsageError(f"video {self.path} must end in {' or '.join(VIDEO_FORMATS)}")
        if not 1 <= fps <= 60:
            raise ConfigError("fps", f"frames per second in 1..60 (got {fps:g})")
        check_parent(self.path)
        self.fps = fps
        self.size = size
        if distance is None:
            distance = DEFAULT_DISTANCE if extent is None else camera_distance(extent)
        self.camera = Camera(width=size[0], height=size[1], distance=distance)
        self.extent = extent
        self.trail: list[tuple[float, float]] = []
        self.tally = Tally(capacity)
        self.frames = 0
        self._sink: _FrameSink = (
            _Mp4Sink(self.path, fps) if suffix == ".mp4" else _GifSink(self.path, fps)
        )
        self._scene: Scene | None = None
        self._font = _font(max(10, size[1] // 18))
        self._map_font = _font(max(8, size[1] // 24))

    def on_control(self, state: ControlState, scene: Scene) -> None:
        """Learn which scene to film; the first frame is taken at time 0."""
        self._scene = scene
        self._maybe_render(state.t)

    def on_step(
        self, t: float, torques: Sequence[float], velocities: Sequence[float], energy: float
    ) -> None:
        """Count the energy; take a frame when the next frame time is reached."""
        self.tally.add(energy)
        self._maybe_render(t)

    def finish(self, measures: Measures) -> None:
        """Write the file."""
        self._sink.close()

    def close(self) -> None:
        """Stop the encoder after a failed replay (its file is discarded by the caller)."""
        with contextlib.suppress(OSError):
            self._sink.close()

    def _maybe_render(self, t: float) -> None:
        # Frames sit on the 1/fps grid; the tolerance absorbs the step sum's rounding.
        if self._scene is None or t + 1e-9 < self.frames / self.fps:
            return
        rgb = self._scene.render(self.camera)
        x, y = self._scene.core_pose()[:2]
        self.trail.append((float(x), float(y)))
        text = f"t {t:5.2f} s   charge {self.tally.charge:.3f} J"
        self._sink.add(self._caption(rgb, text))
        self.frames += 1

    def _caption(self, rgb: Frame, text: str) -> Frame:
        from PIL import Image, ImageDraw

        picture = Image.fromarray(np.ascontiguousarray(rgb))
        draw = ImageDraw.Draw(picture)
        margin = max(2, self.size[1] // 60)
        box = draw.textbbox((margin, margin), text, font=self._font)
        pad = (box[0] - margin, box[1] - margin, box[2] + margin, box[3] + margin)
        draw.rectangle(pad, fill=(0, 0, 0))
        draw.text((margin, margin), text, fill=(255, 255, 255), font=self._font)
        self._draw_map(draw, margin)
        return np.asarray(picture, dtype=np.uint8)

    def _draw_map(self, draw: Any, margin: int) -> None:
        """The trail seen from above in the bottom-right corner, with its scale bar."""
        side = max(24, min(self.size) // 3)
        left, top = self.size[0] - side - margin, self.size[1] - side - margin
        draw.rectangle((left, top, left + side, top + side), fill=(255, 255, 255), outline=0)
        points = np.array(self.trail)
        low, high = points.min(axis=0), points.max(axis=0)
        centre = (low + high) / 2
        # The map spans the trail and the robot's own size, never less than 10 cm.
        span = max(float((high - low).max()), self.extent or 0.0, 0.1) * 1.2
        inner = side - 2 * margin
        scale = inner / span  # pixels per metre

        def pixel(point: Any) -> tuple[float, float]:
            dx, dy = (point - centre) * scale
            return left + side / 2 + dx, top + side / 2 - dy  # north (+y) up

        path = [pixel(p) for p in points]
        if len(path) > 1:
            draw.line(path, fill=(214, 32, 32), width=max(1, side // 40))
        cx, cy = path[-1]
        dot = max(2, side // 25)
        draw.ellipse((cx - dot, cy - dot, cx + dot, cy + dot), fill=(0, 0, 0))
        bar = scale_bar(span / 3)
        length = bar * scale
        x0, y0 = left + margin, top + margin
        draw.line((x0, y0, x0 + length, y0), fill=(0, 0, 0), width=max(1, side // 40))
        label = f"{bar * 100:g} cm"
        draw.text((x0, y0 + max(1, side // 40) + 1), label, fill=(0, 0, 0), font=self._map_font)


def _font(size: int) -> Any:
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=size)
    except (TypeError, OSError):  # Pillow without FreeType: the fixed bitmap font
        return ImageFont.load_default()


class _FrameSink(Protocol):
    def add(self, frame: Frame) -> None: ...
    def close(self) -> None: ...


class _Mp4Sink:
    """Streams frames to ffmpeg (H.264), so long runs do not pile up in memory.

    The encoder's failure is this sink's failure: its exit status is checked, and so is
    the file it leaves (an MP4 whose boxes fill the file exactly), so a full disk never
    passes for a video. Failures are :class:`OSError` naming the cause in one line, which
    :meth:`revolt.outputs.Outputs.replacing` reports against the target (exit 1).
    """

    def __init__(self, path: Path, fps: float) -> None:
        from imageio_ffmpeg import get_ffmpeg_exe

        self.path = path
        self.fps = fps
        # ffmpeg's messages go to a file, which (unlike a pipe) never fills up and blocks it.
        self._log = tempfile.TemporaryFile()  # noqa: SIM115 (closed with the encoder)
        self._command = [get_ffmpeg_exe(), "-nostdin", "-hide_banner", "-v", "error", "-y"]
        self._process: subprocess.Popen[bytes] | None = None
        self._open = True

    def add(self, frame: Frame) -> None:
        process = self._process or self._start(frame.shape[1], frame.shape[0])
        assert process.stdin is not None
        try:
            process.stdin.write(np.ascontiguousarray(frame, dtype=np.uint8).tobytes())
        except OSError:  # the encoder has stopped (a full disk): say why it did
            self._open = False
            process.stdin.close()
            process.wait()
            raise self._failure(process.returncode) from None

    def close(self) -> None:
        if not self._open:
            return
        self._open = False
        process = self._process
        if process is None:
            return
        assert process.stdin is not None
        with contextlib.suppress(OSError):
            process.stdin.close()
        code = process.wait()
        if code != 0:
            raise self._failure(code)
        problem = mp4_problem(self.path)
        if problem is not None:
            raise OSError(errno.EIO, f"the video encoder left {problem}")

    def _start(self, width: int, height: int) -> subprocess.Popen[bytes]:
        source = ["-f", "rawvideo", "-pix_fmt", "rgb24", "-s", f"{width}x{height}"]
        rate = ["-r", str(Fraction(self.fps).limit_denominator())]
        # yuv420p needs even sides; quality as imageio's default (crf 25).
        even = ["-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2"]
        target = ["-an", "-c:v", "libx264", "-pix_fmt", "yuv420p", "-crf", "25", "-f", "mp4"]
        try:
            self._process = subprocess.Popen(
                [*self._command, *source, *rate, "-i", "-", *even, *target, str(self.path)],
                stdin=subprocess.PIPE,
                stdout=subprocess.DEVNULL,
                stderr=self._log,
                # Ctrl-C reaches the whole group: the encoder must not die before the
                # replay stops it (the temporary file is removed either way).
                start_new_session=True,
            )
        except OSError as exc:
            raise OSError(exc.errno, f"cannot start the video encoder: {exc.strerror}") from None
        return self._process

    def _failure(self, code: int) -> OSError:
        self._log.seek(0)
        lines = self._log.read().decode("utf-8", "replace").strip().splitlines()
        self._log.close()
        if any("No space left on device" in line for line in lines):
            return OSError(errno.ENOSPC, "No space left on device")
        last = lines[-1].strip() if lines else "no message"
        return OSError(errno.EIO, f"the video encoder failed (exit code {code}: {last})")


def mp4_problem(path: str | Path) -> str | None:
    """What is wrong with an MP4 file's top-level boxes (None if they are whole).

    A complete file is a chain of boxes (size, type) that starts with ``ftyp``, holds a
    ``moov`` (the index a player needs) and ends exactly at the end of the file; a file
    cut short by a full disk fails one of these.
    """
    data = Path(path).read_bytes()
    offset, kinds = 0, []
    while offset + 8 <= len(data):
        size, kind = struct.unpack(">I4s", data[offset : offset + 8])
        if size == 1 and offset + 16 <= len(data):
            size = struct.unpack(">Q", data[offset + 8 : offset + 16])[0]
        if size < 8:
            return "a damaged MP4 file"
        kinds.append(kind)
        offset += size
    if not kinds or kinds[0] != b"ftyp":
        return "no MP4 file" if data else "an empty file"
    if offset != len(data):
        return "an MP4 file cut short"
    return None if b"moov" in kinds else "an MP4 file without its index (no moov box)"


class _GifSink:
    """Collects frames and writes an endlessly looping gif at the end (as Pillow must)."""

    def __init__(self, path: Path, fps: float) -> None:
        self.path = path
        self.fps = fps
        self.frames: list[Frame] = []
        self._open = True

    def add(self, frame: Frame) -> None:
        self.frames.append(frame)

    def close(self) -> None:
        if not self._open or not self.frames:
            return
        self._open = False
        from PIL import Image

        first, *rest = (Image.fromarray(frame) for frame in self.frames)
        with open(self.path, "wb") as handle:  # OSError: reported by the caller's Outputs
            first.save(
                handle,
                format="GIF",
                save_all=True,
                append_images=rest,
                duration=round(1000.0 / self.fps),
                loop=0,
            )
