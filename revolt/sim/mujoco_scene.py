"""What a recorder sees of a MuJoCo run: the core's pose, the hinge angles, pictures.

The episode shows the scene the state of the step it is reporting (:meth:`MujocoScene.show`),
so the scene reads a copy and never the simulation's own data. Pictures come from a second
model of the same robot with a light and a checkered ground (nothing that moves is
different), rendered offscreen by ``mujoco.Renderer`` (headless through EGL unless
``MUJOCO_GL`` says otherwise; see :mod:`revolt.sim`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import mujoco
import numpy as np
import numpy.typing as npt

from revolt.errors import RevoltError
from revolt.measures import Pose
from revolt.sim.mujoco_model import MujocoRobot, compile_robot
from revolt.sim.recording import Camera, Frame
from revolt.sim.settings import SimSettings
from revolt.sim.tasks import TaskSettings

__all__ = ["MujocoScene", "core_pose", "pose_of"]

Array = npt.NDArray[np.float64]

#: PyBullet's camera yaw 0 looks along +y; MuJoCo's azimuth 0 looks along +x.
_YAW_TO_AZIMUTH = 90.0


def core_pose(centre: tuple[float, float, float], qpos: Array) -> Pose:
    """The core's pose in ``qpos``: its part's centre of mass and its orientation.

    PyBullet reports a base's pose at its centre of mass (the core with the bricks and
    hinge frames fused to it), so MuJoCo's is given the same way, quaternion ``x y z w``.
    ``centre`` is that centre of mass in the core's frame. Plain floats: this runs at every
    control step, where numpy's per-call cost would be most of the work.
    """
    return pose_of(centre, qpos[:7].tolist())


def pose_of(centre: tuple[float, float, float], free: Sequence[float]) -> Pose:
    """:func:`core_pose` from the free joint's 7 numbers of ``qpos`` as plain floats."""
    x, y, z, w, a, b, c = free
    i, j, k = centre
    # v + 2w (u x v) + 2 u x (u x v), for the unit quaternion (w, u) and v the centre
    tx, ty, tz = 2.0 * (b * k - c * j), 2.0 * (c * i - a * k), 2.0 * (a * j - b * i)
    px = i + w * tx + (b * tz - c * ty)
    py = j + w * ty + (c * tx - a * tz)
    pz = k + w * tz + (a * ty - b * tx)
    return (x + px, y + py, z + pz, a, b, c, w)


class MujocoScene:
    """A read-only view of a MuJoCo run for recorders (:class:`revolt.sim.Scene`)."""

    def __init__(
        self, robot: MujocoRobot, urdf: str, settings: SimSettings, task: TaskSettings | None = None
    ) -> None:
        self.robot = robot
        self.urdf = urdf
        self.settings = settings
        self.task = task
        self.qpos: Array = robot.start
        self._picture: _Picture | None = None

    def show(self, qpos: Array) -> None:
        """The state the scene shows from now on (the episode's current step)."""
        self.qpos = qpos

    def core_pose(self) -> Pose:
        return core_pose(self.robot.centre, self.qpos)

    def joint_angles(self) -> tuple[float, ...]:
        return tuple(float(v) for v in self.qpos[self.robot.angles])

    def render(self, camera: Camera) -> Frame:
        """The robot from ``camera``, which looks at the point on the ground below the core."""
        if self._picture is None:
            self._picture = _Picture(self.urdf, self.settings, self.task)
        x, y = self.core_pose()[:2]
        return self._picture.render(self.qpos, camera, (x, y))

    def close(self) -> None:
        """Release the renderer's graphics context."""
        if self._picture is not None:
            self._picture.close()
            self._picture = None


class _Picture:
    """The robot's visual model, its data and an offscreen renderer of the camera's size."""

    def __init__(self, urdf: str, settings: SimSettings, task: TaskSettings | None) -> None:
        self.model = compile_robot(urdf, settings, visual=True, task=task).model
        self.data = mujoco.MjData(self.model)
        self.renderer: Any = None
        self.size = (0, 0)

    def render(self, qpos: Array, camera: Camera, target: tuple[float, float]) -> Frame:
        self._open(camera.width, camera.height)
        self.data.qpos[:] = qpos
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_camlight(self.model, self.data)
        view = mujoco.MjvCamera()
        view.type = mujoco.mjtCamera.mjCAMERA_FREE
        view.lookat[:] = (target[0], target[1], 0.0)
        view.distance = camera.distance
        view.azimuth = camera.yaw + _YAW_TO_AZIMUTH
        view.elevation = camera.pitch
        self.renderer.update_scene(self.data, view)
        frame: Frame = np.ascontiguousarray(self.renderer.render(), dtype=np.uint8)
        return frame

    def _open(self, width: int, height: int) -> None:
        if self.renderer is not None and self.size == (width, height):
            return
        self.close()
        try:
            self.renderer = mujoco.Renderer(self.model, height=height, width=width)
        except Exception as exc:  # no OpenGL at all: one line, not a traceback
            raise RevoltError(f"MuJoCo cannot render here ({exc}); try MUJOCO_GL=egl") from None
        self.size = (width, height)

    def close(self) -> None:
        if self.renderer is not None:
            self.renderer.close()
            self.renderer = None
