"""Re-simulate a stored robot exactly, and record what it does.

- :func:`replay` / :func:`prepare` (:mod:`revolt.replay.check`): rebuild a stored robot,
  simulate it again and compare every measure with the stored one, bit for bit;
- :class:`TrajectoryRecorder`: one row per control step (pose, joint angles, power,
  charge), written as CSV;
- :class:`VideoRecorder`: frames from the engine's software renderer, the camera on the
  core at a distance framed on the robot's extent (:func:`robot_extent`), a map of its
  trail with a scale bar in a corner, written as mp4 or gif without a display or GPU;
- :func:`energy_split` (:mod:`revolt.replay.split`): where a stored robot's electrical
  energy goes (idle, holding a joint still, moving), whatever measure charged its run.

Recorders watch through the simulation's :class:`~revolt.sim.Recorder` hooks, which only
read the world between steps, so recording never changes the result.
"""

from revolt.replay.check import (
    POSE_NAMES,
    PreparedReplay,
    ReplayRecorder,
    ReplayResult,
    compare_measures,
    flat_measures,
    prepare,
    replay,
    same_value,
)
from revolt.replay.split import (
    HOLDING_SPEED,
    EnergySplit,
    SplitRecorder,
    energy_split,
    split_run,
)
from revolt.replay.trajectory import TrajectoryRecorder, euler_angles
from revolt.replay.video import (
    VIDEO_FORMATS,
    VideoRecorder,
    camera_distance,
    robot_extent,
    scale_bar,
)

__all__ = [
    "HOLDING_SPEED",
    "POSE_NAMES",
    "VIDEO_FORMATS",
    "EnergySplit",
    "PreparedReplay",
    "ReplayRecorder",
    "ReplayResult",
    "SplitRecorder",
    "TrajectoryRecorder",
    "VideoRecorder",
    "camera_distance",
    "compare_measures",
    "energy_split",
    "euler_angles",
    "flat_measures",
    "prepare",
    "replay",
    "robot_extent",
    "same_value",
    "scale_bar",
    "split_run",
]
