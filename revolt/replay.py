"""Re-simulate a stored robot exactly, and record what it does.

A stored robot is rebuilt from its genotype and its experiment's stored settings and run
again through the same :func:`revolt.sim.simulate` the evolution used. PyBullet is
bit-identical for the same inputs, so every replayed measure must equal the stored one to
the last bit; :func:`replay` compares them and lists any difference.

Recorders watch the replay through the simulation's :class:`~revolt.sim.Recorder` hooks,
which only read the physics state between steps, so recording never changes the result:

- :class:`TrajectoryRecorder`: one row per control step (pose, joint angles, power, charge);
- :class:`VideoRecorder`: frames from PyBullet's software renderer, camera on the core,
  written as mp4 or gif without a display or GPU;
- :class:`GuiViewer`: a PyBullet window that mirrors the headless run in real time.
"""

from __future__ import annotations

import csv
import ctypes
import ctypes.util
import dataclasses
import math
import os
import shutil
import sys
import tempfile
import time
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any, Protocol

import numpy as np
import numpy.typing as npt

from revolt.body import BodyLimits, Robot, descriptors, develop
from revolt.config import ExperimentConfig
from revolt.errors import ConfigError, UsageError
from revolt.genotype import from_json
from revolt.sim import Measures, Recorder, SimSettings, simulate
from revolt.sim.bullet import pb
from revolt.store import RobotRecord, RobotRow, Store

__all__ = [
    "BEST_BY",
    "POSE_NAMES",
    "VIDEO_FORMATS",
    "GuiViewer",
    "ReplayRecorder",
    "ReplayResult",
    "TrajectoryRecorder",
    "VideoRecorder",
    "best_robot",
    "compare_measures",
    "flat_measures",
    "parse_size",
    "rebuild",
    "replay",
    "replay_settings",
    "require_display",
    "same_value",
]

#: What ``best_robot`` can rank by; the other one breaks ties.
BEST_BY = ("speed", "charge")
#: Names of the seven numbers of a stored pose: position (m), orientation quaternion.
POSE_NAMES = ("x", "y", "z", "qx", "qy", "qz", "qw")
#: Video file types :class:`VideoRecorder` writes.
VIDEO_FORMATS = (".mp4", ".gif")

Frame = npt.NDArray[np.uint8]


# --- rebuilding and comparing --------------------------------------------------------------


def replay_settings(record: RobotRecord) -> tuple[SimSettings, BodyLimits]:
    """The simulation settings and body limits the robot's experiment evaluated it with."""
    config = ExperimentConfig.from_dict(record.config)
    return config.simulation, config.body


def rebuild(record: RobotRecord) -> Robot:
    """Develop the stored genotype exactly as the evaluation did.

    This must stay the same call as in :func:`revolt.sim.evaluate`, or replays drift.
    """
    config = ExperimentConfig.from_dict(record.config)
    return develop(from_json(record.row.genotype_json), config.body, config.genotype.iterations)


def same_value(a: Any, b: Any) -> bool:
    """Whether two measure values are identical: floats bit for bit (NaN equals NaN)."""
    if isinstance(a, float) or isinstance(b, float):
        if isinstance(a, bool) or isinstance(b, bool):
            return False
        if not (isinstance(a, int | float) and isinstance(b, int | float)):
            return False
        return float(a).hex() == float(b).hex()
    return bool(a == b) and type(a) is type(b)


def flat_measures(measures: Mapping[str, Any]) -> dict[str, Any]:
    """Measures with the pose spread out (``final_pose.x`` ...) and descriptors dropped."""
    flat: dict[str, Any] = {}
    for key, value in measures.items():
        if key == "descriptors":
            continue
        if key == "final_pose":
            pose = list(value)
            names = POSE_NAMES if len(pose) == len(POSE_NAMES) else map(str, range(len(pose)))
            flat.update({f"final_pose.{n}": float(v) for n, v in zip(names, pose, strict=True)})
        else:
            flat[key] = value
    return flat


def compare_measures(
    stored: Mapping[str, Any],
    replayed: Mapping[str, Any],
    stored_descriptors: Mapping[str, float] | None = None,
    replayed_descriptors: Mapping[str, float] | None = None,
) -> list[str]:
    """Names of the stored measures (and descriptors) the replay does not reproduce exactly.

    Every stored measure counts, the pose number by number; one the replay lacks is a
    difference too. A measure only the replay has (added since the robot was stored) is
    not, since there is nothing to compare it with.
    """
    old, new = flat_measures(stored), flat_measures(replayed)
    differences = [key for key in old if key not in new or not same_value(old[key], new[key])]
    if stored_descriptors is not None and replayed_descriptors is not None:
        for key, value in stored_descriptors.items():
            other = replayed_descriptors.get(key)
            if other is None or not same_value(float(value), float(other)):
                differences.append(f"descriptors.{key}")
    return differences


@dataclass(frozen=True)
class ReplayResult:
    """A replay next to what was stored.

    ``checked`` is False when the replay ran for another duration than the stored
    evaluation; then the measures are not compared and ``matched`` is None.
    """

    robot_id: str
    experiment: str
    repetition: int
    duration: float
    stored_duration: float
    stored: dict[str, Any]
    replayed: dict[str, Any]
    checked: bool
    differences: tuple[str, ...]

    @property
    def matched(self) -> bool | None:
        """True when every stored measure was reproduced bit for bit; None if unchecked."""
        return None if not self.checked else not self.differences

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict (what ``revolt replay --json`` prints)."""
        return {
            "robot_id": self.robot_id,
            "experiment": self.experiment,
            "repetition": self.repetition,
            "duration": self.duration,
            "stored_duration": self.stored_duration,
            "checked": self.checked,
            "matched": self.matched,
            "differences": list(self.differences),
            "stored": self.stored,
            "replayed": self.replayed,
        }


class ReplayRecorder(Recorder, Protocol):
    """A :class:`~revolt.sim.Recorder` that is told when the replay is over."""

    def finish(self, measures: Measures) -> None:
        """After a complete run, with its measures (the world still holds the robot)."""

    def close(self) -> None:
        """Release files and clients; called after every replay, even a failed one."""


def replay(
    record: RobotRecord,
    duration: float | None = None,
    recorders: Sequence[ReplayRecorder] = (),
) -> ReplayResult:
    """Simulate a stored robot again and compare its measures with the stored ones.

    ``duration`` (s) overrides the stored simulated time; a different one turns the
    comparison off. Without recorders the run is exactly an evaluation's hot loop.
    """
    settings, _ = replay_settings(record)
    stored_duration = settings.duration
    if duration is not None:
        settings = _with_duration(settings, duration)
    robot = rebuild(record)
    replayed = _watched_run(robot, settings, recorders).to_dict()
    stored = {**record.row.measures, "descriptors": dict(record.row.descriptors)}
    checked = settings.duration == stored_duration
    differences: list[str] = []
    if checked:
        differences = compare_measures(
            record.row.measures, replayed, record.row.descriptors, descriptors(robot.body)
        )
    return ReplayResult(
        robot_id=record.row.id,
        experiment=record.experiment,
        repetition=record.repetition,
        duration=settings.duration,
        stored_duration=stored_duration,
        stored=stored,
        replayed=replayed,
        checked=checked,
        differences=tuple(differences),
    )


def _watched_run(
    robot: Robot, settings: SimSettings, recorders: Sequence[ReplayRecorder]
) -> Measures:
    """Simulate with the recorders watching; none at all keeps the plain hot loop."""
    watcher: Recorder | None = None
    if len(recorders) == 1:
        watcher = recorders[0]
    elif recorders:
        watcher = _Fanout(recorders)
    try:
        measures = simulate(robot, settings, watcher)
        for recorder in recorders:
            recorder.finish(measures)
    finally:
        for recorder in recorders:
            recorder.close()
    return measures


def _with_duration(settings: SimSettings, duration: float) -> SimSettings:
    try:
        return dataclasses.replace(settings, duration=duration)
    except ConfigError as exc:
        raise UsageError(f"--duration {exc.problem}") from None


class _Fanout:
    """Passes every hook on to several recorders, in order."""

    def __init__(self, recorders: Sequence[Recorder]) -> None:
        self.recorders = list(recorders)

    def on_control(
        self,
        t: float,
        client: int,
        body_id: int,
        core_pose: Any,
        joint_angles: Sequence[float],
        power: float,
        charge: float,
    ) -> None:
        for recorder in self.recorders:
            recorder.on_control(t, client, body_id, core_pose, joint_angles, power, charge)

    def on_step(
        self, t: float, torques: Sequence[float], velocities: Sequence[float], energy: float
    ) -> None:
        for recorder in self.recorders:
            recorder.on_step(t, torques, velocities, energy)


# --- picking the best robot ----------------------------------------------------------------


def best_robot(store: Store, experiment: str | None = None, by: str = "speed") -> str:
    """The id of the top robot of the last generation of every repetition of an experiment.

    ``by`` is ``speed`` (ties broken by remaining charge) or ``charge`` (ties broken by
    speed); remaining ties go to the smallest id. ``experiment`` may be left out only when
    the database holds a single experiment. Invalid robots never win.
    """
    if by not in BEST_BY:
        raise UsageError(f"--by {by!r}; allowed: {', '.join(BEST_BY)}")
    name = _chosen_experiment(store, experiment)
    found = store.find_experiment(name)
    if found is None:
        known = ", ".join(e.name for e in store.experiments())
        raise UsageError(f"no experiment {name!r} in {store.label}; stored: {known}")
    members: list[RobotRow] = []
    for run in store.runs(found.id):
        last = store.last_generation(run.id)
        if last is not None:
            members.extend(last[1])
    ranked = [row for row in members if _rankable(row)]
    if not ranked:
        raise UsageError(f"experiment {name!r} has no valid robot in a stored last generation")
    primary, secondary = ("speed", "remaining_charge")
    if by == "charge":
        primary, secondary = secondary, primary
    ranked.sort(key=lambda row: (-row.measures[primary], -row.measures[secondary], row.id))
    return ranked[0].id


def _chosen_experiment(store: Store, experiment: str | None) -> str:
    if experiment is not None:
        return experiment
    names = [e.name for e in store.experiments()]
    if not names:
        raise UsageError(f"{store.label} holds no experiment")
    if len(names) > 1:
        raise UsageError(
            f"{store.label} holds several experiments ({', '.join(names)}): "
            "choose one with --experiment"
        )
    return names[0]


def _rankable(row: RobotRow) -> bool:
    m = row.measures
    return bool(m.get("valid")) and all(
        isinstance(m.get(k), int | float) and math.isfinite(m[k])
        for k in ("speed", "remaining_charge")
    )


# --- trajectory ----------------------------------------------------------------------------


class _Tally:
    """Energy the battery delivered so far, from the per-step energies.

    The battery cannot give more than it holds (the last step of a depleted run is cut),
    so the tally stops at the capacity, like the stored energy does.
    """

    def __init__(self, capacity: float) -> None:
        self.capacity = capacity
        self.drawn = 0.0

    def add(self, energy: float) -> None:
        self.drawn += energy

    @property
    def used(self) -> float:
        return min(self.capacity, self.drawn)

    @property
    def charge(self) -> float:
        return self.capacity - self.used


class TrajectoryRecorder:
    """The run at each control step: time, core pose, joint angles, power and charge.

    Row ``k`` holds the state at time ``t_k`` (s): core position (m) and roll, pitch, yaw
    (rad), joint angles (rad, joint order), ``power``, the mean power (W) drawn over the
    interval ``(t_{k-1}, t_k]`` (0 in the first row), and ``charge``, what is left in the
    battery (J). So ``sum(power_k * (t_k - t_{k-1}))`` is the energy used. A last row at
    the end of the run covers the steps after the last control step.
    """

    def __init__(self, capacity: float) -> None:
        self.tally = _Tally(capacity)
        self.rows: list[list[float]] = []
        self.joints = 0
        self._source: tuple[int, int] | None = None
        self._logged = 0.0

    @property
    def columns(self) -> list[str]:
        """The CSV header: ``time, x, y, z, roll, pitch, yaw, joint0.., power, charge``."""
        joints = [f"joint{k}" for k in range(self.joints)]
        return ["time", "x", "y", "z", "roll", "pitch", "yaw", *joints, "power", "charge"]

    def on_control(
        self,
        t: float,
        client: int,
        body_id: int,
        core_pose: Sequence[float],
        joint_angles: Sequence[float],
        power: float,
        charge: float,
    ) -> None:
        """One row per control step; the simulation gives the charge."""
        self._source = (client, body_id)
        self.joints = len(joint_angles)
        self._add_row(t, core_pose, joint_angles, charge)

    def on_step(
        self, t: float, torques: Sequence[float], velocities: Sequence[float], energy: float
    ) -> None:
        """Count the step's energy towards the next row's power."""
        self.tally.add(energy)

    def finish(self, measures: Measures) -> None:
        """Add the row at the end of the run (unless it ended on a control step)."""
        if self._source is None or (self.rows and measures.lifetime <= self.rows[-1][0]):
            return
        client, body = self._source
        position, orientation = pb.getBasePositionAndOrientation(body, physicsClientId=client)
        angles = _joint_angles(client, body)
        # A valid run's stored charge is the exact one; an invalid run stores the worst
        # objective (no charge), so the row keeps what was physically left instead.
        charge = measures.remaining_charge if measures.valid else self.tally.charge
        self._add_row(measures.lifetime, (*position, *orientation), angles, charge)

    def close(self) -> None:
        """Nothing to release: the rows stay in memory until :meth:`write_csv`."""

    def _add_row(
        self, t: float, pose: Sequence[float], angles: Sequence[float], charge: float
    ) -> None:
        used = self.tally.used
        interval = t - self.rows[-1][0] if self.rows else 0.0
        power = (used - self._logged) / interval if interval > 0.0 else 0.0
        self._logged = used
        roll, pitch, yaw = pb.getEulerFromQuaternion(pose[3:7])
        self.rows.append([t, *pose[:3], roll, pitch, yaw, *angles, power, charge])

    def write_csv(self, path: str | Path) -> None:
        """Write the rows with a header; floats keep full precision."""
        with _opened(path, "w", newline="") as handle:
            writer = csv.writer(handle)
            writer.writerow(self.columns)
            writer.writerows([repr(float(v)) for v in row] for row in self.rows)


def _joint_angles(client: int, body: int) -> list[float]:
    """Revolute joint angles in joint order (the URDF names them ``joint0``, ``joint1``...)."""
    named: dict[int, float] = {}
    for index in range(pb.getNumJoints(body, physicsClientId=client)):
        info = pb.getJointInfo(body, index, physicsClientId=client)
        if info[2] == pb.JOINT_REVOLUTE:
            angle = pb.getJointState(body, index, physicsClientId=client)[0]
            named[int(info[1].decode()[5:])] = float(angle)
    return [named[k] for k in sorted(named)]


# --- video ---------------------------------------------------------------------------------


def parse_size(text: str) -> tuple[int, int]:
    """``"320x240"`` -> ``(320, 240)``; both even (video codecs need it), 16 to 3840."""
    width, sep, height = text.lower().partition("x")
    if not (sep and width.isdigit() and height.isdigit()):
        raise UsageError(f"--size must look like 320x240 (got {text!r})")
    size = int(width), int(height)
    if not all(16 <= n <= 3840 and n % 2 == 0 for n in size):
        raise UsageError(f"--size width and height must be even numbers in 16..3840 (got {text})")
    return size


class VideoRecorder:
    """Renders the run headless (PyBullet's software renderer) to an mp4 or gif file.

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
            raise UsageError(f"--fps must be in 1..60 (got {fps:g})")
        _check_parent(self.path)
        self.fps = fps
        self.size = size
        self.distance = distance
        self.tally = _Tally(capacity)
        self.frames = 0
        self._sink: _FrameSink = (
            _Mp4Sink(self.path, fps) if suffix == ".mp4" else _GifSink(self.path, fps)
        )
        self._source: tuple[int, int] | None = None
        self._projection = pb.computeProjectionMatrixFOV(60.0, size[0] / size[1], 0.01, 20.0)
        self._font = _font(max(10, size[1] // 18))

    def on_control(
        self,
        t: float,
        client: int,
        body_id: int,
        core_pose: Sequence[float],
        joint_angles: Sequence[float],
        power: float,
        charge: float,
    ) -> None:
        """Learn which client and body to film; the first frame is taken at time 0."""
        self._source = (client, body_id)
        self._maybe_render(t)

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
        if self._source is None or t + 1e-9 < self.frames / self.fps:
            return
        self._sink.add(self._render(t))
        self.frames += 1

    def _render(self, t: float) -> Frame:
        client, body = self._source or (0, 0)
        (x, y, _), _ = pb.getBasePositionAndOrientation(body, physicsClientId=client)
        view = pb.computeViewMatrixFromYawPitchRoll(
            (x, y, 0.0), self.distance, 45.0, -30.0, 0.0, 2, physicsClientId=client
        )
        width, height = self.size
        image = pb.getCameraImage(
            width,
            height,
            view,
            self._projection,
            renderer=pb.ER_TINY_RENDERER,
            physicsClientId=client,
        )[2]
        rgb = np.asarray(image, dtype=np.uint8).reshape(height, width, 4)[:, :, :3]
        return self._caption(rgb, f"t {t:5.2f} s   charge {self.tally.charge:.3f} J")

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
        with _opened(self.path, "wb") as handle:
            first.save(
                handle,
                format="GIF",
                save_all=True,
                append_images=rest,
                duration=round(1000.0 / self.fps),
                loop=0,
            )


# --- GUI -----------------------------------------------------------------------------------


def require_display() -> None:
    """Raise :class:`UsageError` when PyBullet's GUI has no display to open on.

    On Linux the GUI is an X11 window, so it needs ``DISPLAY`` and an X server answering
    there: PyBullet itself ends the whole process when it cannot connect, so the display
    is tried first. Other systems always have a window system.
    """
    if not sys.platform.startswith("linux"):
        return
    display = os.environ.get("DISPLAY")
    if not display:
        raise UsageError(
            "--gui needs a display and DISPLAY is not set; use --video PATH to render "
            "the replay without one"
        )
    if not _display_answers(display):
        raise UsageError(
            f"--gui cannot open the display {display} (no X server answers there); "
            "use --video PATH to render the replay without one"
        )


def _display_answers(display: str) -> bool:
    """Whether an X server accepts a connection on ``display`` (through libX11)."""
    library = ctypes.util.find_library("X11")
    if library is None:  # PyBullet's window needs libX11 as well
        return False
    x11 = ctypes.CDLL(library)
    x11.XOpenDisplay.argtypes = [ctypes.c_char_p]
    x11.XOpenDisplay.restype = ctypes.c_void_p
    x11.XCloseDisplay.argtypes = [ctypes.c_void_p]
    handle = x11.XOpenDisplay(display.encode())
    if not handle:
        return False
    x11.XCloseDisplay(handle)
    return True


class GuiViewer:
    """A second PyBullet client that shows the headless replay as it runs.

    The physics stays in the replay's DIRECT client; the viewer holds a copy of the robot
    and is given the core pose and joint angles ``rate`` times per simulated second. Its
    own copy is never stepped, so watching cannot change the result. ``mode`` is
    ``pybullet.GUI`` for a window (``pybullet.DIRECT`` gives a viewer without one).
    """

    def __init__(
        self,
        urdf: str,
        mode: int = pb.GUI,
        realtime: bool = True,
        rate: float = 60.0,
        hold: float = 2.0,
    ) -> None:
        self.client = pb.connect(mode)
        if self.client < 0:
            raise UsageError("PyBullet could not open its GUI window on this display")
        self.window = mode == pb.GUI
        if self.window:
            pb.configureDebugVisualizer(pb.COV_ENABLE_GUI, 0, physicsClientId=self.client)
        self.realtime = realtime
        self.rate = rate
        self.hold = hold
        self.updates = 0
        self._dir = tempfile.mkdtemp(prefix="revolt-view-")
        self.body = self._load(urdf)
        self._joints = [
            j
            for j in range(pb.getNumJoints(self.body, physicsClientId=self.client))
            if pb.getJointInfo(self.body, j, physicsClientId=self.client)[2] == pb.JOINT_REVOLUTE
        ]
        self._source: tuple[int, int] | None = None
        self._started = 0.0
        self._closed = False

    def _load(self, urdf: str) -> int:
        c = self.client
        plane = pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=c)
        pb.createMultiBody(0.0, plane, physicsClientId=c)
        path = os.path.join(self._dir, "robot.urdf")
        with open(path, "w", encoding="utf-8") as handle:
            handle.write(urdf)
        body: int = pb.loadURDF(path, physicsClientId=c)
        return body

    def on_control(
        self,
        t: float,
        client: int,
        body_id: int,
        core_pose: Sequence[float],
        joint_angles: Sequence[float],
        power: float,
        charge: float,
    ) -> None:
        """Start the clock at the first control step, then follow the run."""
        if self._source is None:
            self._source = (client, body_id)
            self._started = time.perf_counter()
        self._follow(t)

    def on_step(
        self, t: float, torques: Sequence[float], velocities: Sequence[float], energy: float
    ) -> None:
        """Copy the state ``rate`` times per simulated second, pacing to the wall clock."""
        self._follow(t)

    def finish(self, measures: Measures) -> None:
        """Show the final state for ``hold`` seconds."""
        self._follow(measures.lifetime, force=True)
        if self.realtime and not self._closed:
            time.sleep(self.hold)

    def close(self) -> None:
        """Close the window and remove the viewer's URDF copy."""
        if pb.isConnected(self.client):
            pb.disconnect(self.client)
        shutil.rmtree(self._dir, ignore_errors=True)

    def _follow(self, t: float, force: bool = False) -> None:
        if self._closed or self._source is None:
            return
        if not force and t + 1e-9 < self.updates / self.rate:
            return
        self.updates += 1
        client, body = self._source
        position, orientation = pb.getBasePositionAndOrientation(body, physicsClientId=client)
        states = pb.getJointStates(body, self._joints, physicsClientId=client)
        try:
            pb.resetBasePositionAndOrientation(
                self.body, position, orientation, physicsClientId=self.client
            )
            for joint, state in zip(self._joints, states, strict=True):
                pb.resetJointState(self.body, joint, state[0], physicsClientId=self.client)
            if self.window:  # keep the core in view, as the video camera does
                pb.resetDebugVisualizerCamera(
                    0.8, 45.0, -30.0, (position[0], position[1], 0.0), physicsClientId=self.client
                )
        except pb.error:
            self._closed = True  # the window was closed: let the replay finish unwatched
            return
        if self.realtime:
            time.sleep(max(0.0, self._started + t - time.perf_counter()))

    def pose(self) -> tuple[float, ...]:
        """The viewer robot's core pose (position, quaternion), as last copied."""
        position, orientation = pb.getBasePositionAndOrientation(
            self.body, physicsClientId=self.client
        )
        return (*position, *orientation)


# --- files ---------------------------------------------------------------------------------


def _check_parent(path: Path) -> None:
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise UsageError(f"cannot write {path}: folder {parent} does not exist")


@contextmanager
def _opened(path: str | Path, mode: str, newline: str | None = None) -> Iterator[IO[Any]]:
    """``open`` for writing whose failures are one-line :class:`UsageError` messages."""
    try:
        if "b" in mode:
            handle: IO[Any] = open(path, mode)  # noqa: SIM115
        else:
            handle = open(path, mode, encoding="utf-8", newline=newline)  # noqa: SIM115
    except OSError as exc:
        raise UsageError(f"cannot write {path}: {exc.strerror or exc}") from None
    with handle:
        yield handle
