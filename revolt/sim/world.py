"""The PyBullet world: one reused DIRECT client per process.

A fresh client costs 10-17 ms, a reset of a reused one about 1 ms, and results are
bit-identical either way, so each process keeps one client and resets it between robots.
``resetSimulation`` also forgets gravity and solver settings, so :meth:`World.reset`
applies all of them every time. PyBullet caches URDF files by path even across resets;
caching is turned off so the one file per process can be rewritten for every robot.
"""

from __future__ import annotations

import atexit
import os
import shutil
import tempfile
from typing import Any

from revolt.errors import RevoltError
from revolt.sim.bullet import pb
from revolt.sim.settings import SimSettings

GRAVITY = -9.81


class World:
    """A PyBullet DIRECT client with a flat ground plane, reset for every robot."""

    def __init__(self) -> None:
        self.client: int = pb.connect(pb.DIRECT)
        self.ground: int = -1
        self._dir = scratch_dir(os.getpid())
        os.makedirs(self._dir, exist_ok=True)
        self._urdf_path = os.path.join(self._dir, "robot.urdf")

    def reset(self, settings: SimSettings) -> None:
        """Empty the world and re-apply gravity, the step, the solver and the ground."""
        c = self.client
        pb.resetSimulation(physicsClientId=c)
        pb.setPhysicsEngineParameter(
            fixedTimeStep=settings.timestep,
            numSolverIterations=settings.solver_iterations,
            enableFileCaching=0,
            deterministicOverlappingPairs=1,
            physicsClientId=c,
        )
        pb.setGravity(0.0, 0.0, GRAVITY, physicsClientId=c)
        plane = pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=c)
        self.ground = pb.createMultiBody(0.0, plane, physicsClientId=c)
        pb.changeDynamics(self.ground, -1, lateralFriction=settings.friction, physicsClientId=c)

    def load(self, urdf: str, settings: SimSettings) -> int:
        """Load a robot at the origin, unrotated, ``drop_height`` above its rest height.

        Every link gets the ground's friction: PyBullet multiplies the two coefficients
        of a contact, so both must be ``friction`` for the contact to have it.
        """
        c = self.client
        with open(self._urdf_path, "w", encoding="utf-8") as handle:
            handle.write(urdf)
        try:
            body: int = pb.loadURDF(self._urdf_path, (0.0, 0.0, 0.0), physicsClientId=c)
        except pb.error as exc:
            raise RevoltError(f"PyBullet could not load the robot's URDF: {exc}") from None
        links = range(-1, pb.getNumJoints(body, physicsClientId=c))
        for link in links:
            pb.changeDynamics(body, link, lateralFriction=settings.friction, physicsClientId=c)
        lowest = min(pb.getAABB(body, link, physicsClientId=c)[0][2] for link in links)
        (x, y, z), _ = pb.getBasePositionAndOrientation(body, physicsClientId=c)
        pb.resetBasePositionAndOrientation(
            body,
            (x, y, z - lowest + settings.drop_height),
            (0.0, 0.0, 0.0, 1.0),
            physicsClientId=c,
        )
        return body

    def revolute_joints(self, body: int) -> list[int]:
        """Indices of the robot's revolute joints, in the order ``joint0``, ``joint1``, ...

        That is the brain's joint order (the URDF names them after it).
        """
        named: dict[int, int] = {}
        for index in range(pb.getNumJoints(body, physicsClientId=self.client)):
            info = pb.getJointInfo(body, index, physicsClientId=self.client)
            if info[2] != pb.JOINT_REVOLUTE:
                continue
            name = info[1].decode()
            if not (name.startswith("joint") and name[5:].isdigit()):
                raise RevoltError(f"URDF revolute joint {name!r} is not named jointN")
            named[int(name[5:])] = index
        if sorted(named) != list(range(len(named))):
            raise RevoltError(f"URDF revolute joints are not joint0..joint{len(named) - 1}")
        return [named[k] for k in range(len(named))]

    def joint_info(self, body: int, joint: int) -> tuple[Any, ...]:
        """PyBullet's ``getJointInfo`` tuple (limits at [8:12])."""
        return tuple(pb.getJointInfo(body, joint, physicsClientId=self.client))

    def close(self) -> None:
        """Disconnect the client and remove the URDF scratch folder."""
        if pb.isConnected(self.client):
            pb.disconnect(self.client)
        shutil.rmtree(self._dir, ignore_errors=True)


def scratch_dir(pid: int) -> str:
    """The folder where process ``pid`` writes its robot's URDF file.

    Named after the process so that whoever kills a worker can remove it.
    """
    return os.path.join(tempfile.gettempdir(), f"revolt-sim-{pid}")


_world: World | None = None
_world_pid = -1


def get_world() -> World:
    """This process's world, created on first use (a forked child makes its own)."""
    global _world, _world_pid
    if _world is None or _world_pid != os.getpid():
        _world = World()
        _world_pid = os.getpid()
        atexit.register(_world.close)
    return _world
