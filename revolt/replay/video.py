"""A replay rendered headless to an mp4 or gif file, with the time and charge on each frame."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from revolt.errors import ConfigError, UsageError
from revolt.measures import Measures
from revolt.replay.files import check_parent, opened
from revolt.replay.trajectory import Tally
from revolt.sim import Camera, ControlState, Frame, Scene

__all__ = ["VIDEO_FORMATS", "VideoRecorder"]

#: Video file types :class:`VideoRecorder` writes.
VIDEO_FORMATS = (".mp4", ".gif")


class VideoRecorder:
    """Renders the run headless (the engine's software renderer) to an mp4 or gif file.

    A frame is taken every ``1 / fps`` s of simulated time, so the video plays in real
    time; the camera follows the core, and each frame shows the time and remaining charge.
    Rendering only reads the scene, so the physics and the measures stay the same.
    """

    def __init__(
        self,
        path: str | Path,
        capacity: float,
        fps: float = 10.0,
        size: tuple[int, int] = (320, 240),
        distance: float = 0.8,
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
        self.camera = Camera(width=size[0], height=size[1], distance=distance)
        self.tally = Tally(capacity)
        self.frames = 0
        self._sink: _FrameSink = (
            _Mp4Sink(self.path, fps) if suffix == ".mp4" else _GifSink(self.path, fps)
        )
        self._scene: Scene | None = None
        self._font = _font(max(10, size[1] // 18))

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
        """Write what there is (a failed replay still leaves its frames so far)."""
        self._sink.close()

    def _maybe_render(self, t: float) -> None:
        # Frames sit on the 1/fps grid; the tolerance absorbs the step sum's rounding.
        if self._scene is None or t + 1e-9 < self.frames / self.fps:
            return
        rgb = self._scene.render(self.camera)
        self._sink.add(self._caption(rgb, f"t {t:5.2f} s   charge {self.tally.charge:.3f} J"))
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
        return np.asarray(picture, dtype=np.uint8)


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
    """Streams frames to ffmpeg (H.264), so long runs do not pile up in memory."""

    def __init__(self, path: Path, fps: float) -> None:
        import imageio.v2 as imageio

        try:
            self._writer: Any = imageio.get_writer(
                str(path),
                format="FFMPEG",
                fps=fps,
                codec="libx264",
                macro_block_size=2,
                ffmpeg_log_level="error",
            )
        except (OSError, RuntimeError) as exc:
            raise UsageError(f"cannot write video {path}: {exc}") from None
        self._open = True

    def add(self, frame: Frame) -> None:
        self._writer.append_data(frame)

    def close(self) -> None:
        if self._open:
            self._open = False
            self._writer.close()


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
        with opened(self.path, "wb") as handle:
            first.save(
                handle,
                format="GIF",
                save_all=True,
                append_images=rest,
                duration=round(1000.0 / self.fps),
                loop=0,
            )
