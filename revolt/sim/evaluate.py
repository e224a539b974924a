"""One evaluation: develop a genotype, simulate it with its battery, measure it."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

from revolt.body import BodyLimits, Robot, descriptors, develop, to_urdf
from revolt.errors import RevoltError
from revolt.genotype import from_json
from revolt.sim.battery import discharge, make_meter
from revolt.sim.bullet import pb
from revolt.sim.measures import Measures, Pose, balance, exploit, failed, speed_cm_s
from revolt.sim.settings import SimSettings
from revolt.sim.world import get_world

#: Joint targets in radians (joint order) at a simulated time in seconds.
Targets = Callable[[float], npt.NDArray[np.float64]]


class Recorder(Protocol):
    """Hooks for replays (trajectory files, video) and for checking the battery.

    They are called only when a recorder is passed to :func:`simulate`; without one the
    loop does none of this work.
    """

    def on_control(
        self,
        t: float,
        client: int,
        body_id: int,
        core_pose: Pose,
        joint_angles: Sequence[float],
        power: float,
        charge: float,
    ) -> None:
        """At each control step, before new targets are sent.

        ``power`` (W) is what the servos drew during the last physics step, ``charge``
        (J) what is left in the battery.
        """

    def on_step(
        self, t: float, torques: Sequence[float], velocities: Sequence[float], energy: float
    ) -> None:
        """After each physics step ending at ``t``: applied motor torques (N m),
        end-of-step joint velocities (rad/s) and the step's energy (J)."""


def evaluate(
    genotype_json: str, settings: SimSettings, limits: BodyLimits, iterations: int = 3
) -> Measures:
    """Develop a genotype (its JSON form) within ``limits`` and simulate it.

    ``iterations`` is the L-system's rewriting depth; it must be the experiment's
    ``GenotypeSettings.iterations`` so that evaluation and replay build the same body.
    """
    return simulate(develop(from_json(genotype_json), limits, iterations), settings)


def simulate(robot: Robot, settings: SimSettings, recorder: Recorder | None = None) -> Measures:
    """Simulate a developed robot; see :func:`run_episode`."""
    return run_episode(
        to_urdf(robot), robot.brain.targets, settings, recorder, descriptors(robot.body)
    )


def run_episode(
    urdf: str,
    targets: Targets,
    settings: SimSettings,
    recorder: Recorder | None = None,
    body_descriptors: Mapping[str, float] | None = None,
) -> Measures:
    """Simulate the robot described by ``urdf``, driven by ``targets``, and measure it.

    The run lasts ``settings.duration`` unless the battery runs out (the robot stops,
    the run ends there and speed uses the shortened time) or the physics breaks (the run
    is invalid with worst objectives).
    """
    world = get_world()
    world.reset(settings)
    body = world.load(urdf, settings)
    episode = _Episode(world.client, body, world.revolute_joints(body), targets, settings)
    return episode.run(recorder, dict(body_descriptors or {}))


class _Episode:
    """The state of one run; :meth:`_loop` is the hot path."""

    def __init__(
        self, client: int, body: int, joints: list[int], targets: Targets, settings: SimSettings
    ) -> None:
        self.client = client
        self.body = body
        self.joints = joints
        self.targets = targets
        self.settings = settings
        # The servo model honours each hinge's own limits from its URDF <limit>: effort
        # (0.17658 N m) and velocity (5.236 rad/s); PyBullet enforces the angle range.
        limits = [pb.getJointInfo(body, j, physicsClientId=client)[10:12] for j in joints]
        self.efforts = [float(effort) for effort, _ in limits]
        self.velocities = [float(velocity) for _, velocity in limits]
        self.start = self._pose()
        self.last_pose = self.start
        self.states: Sequence[Any] = ()  # the latest joint states
        self.rolls: list[float] = []
        self.pitches: list[float] = []

    def _pose(self) -> Pose:
        position, orientation = pb.getBasePositionAndOrientation(
            self.body, physicsClientId=self.client
        )
        return (*position, *orientation)  # type: ignore[return-value]

    def _command(self, t: float) -> None:
        """Send the brain's targets to the servos (position control within their limits).

        ``setJointMotorControl2`` is used because the array form ignores ``maxVelocity``.
        """
        wanted = self.targets(t).tolist()
        if len(wanted) != len(self.joints):
            raise RevoltError(f"brain gave {len(wanted)} targets for {len(self.joints)} joints")
        for joint, target, effort, velocity in zip(
            self.joints, wanted, self.efforts, self.velocities, strict=True
        ):
            pb.setJointMotorControl2(
                self.body,
                joint,
                pb.POSITION_CONTROL,
                targetPosition=target,
                force=effort,
                maxVelocity=velocity,
                physicsClientId=self.client,
            )

    def _check(self, joint_sum: float) -> str | None:
        """An exploit reason for the current state, or None; remembers the last sane pose."""
        pose = self._pose()
        linear, _ = pb.getBaseVelocity(self.body, physicsClientId=self.client)
        s = self.settings
        reason = exploit(pose[:3], linear, joint_sum, s.max_core_height, s.max_core_speed)
        if reason is None:
            self.last_pose = pose
        return reason

    def run(self, recorder: Recorder | None, body_descriptors: dict[str, float]) -> Measures:
        """Simulate, then turn what happened into measures."""
        s = self.settings
        steps_run, work, depleted, reason = self._loop(recorder)
        if reason is None:
            reason = self._check(self._joint_sum())
        lifetime = steps_run * s.timestep
        if reason is not None:
            return failed(reason, s.capacity, lifetime, self.last_pose, body_descriptors)
        if not self.rolls:
            self._sample()
        energy, remaining, _ = discharge(s.capacity, work)
        return Measures(
            speed=speed_cm_s(self.start, self.last_pose, lifetime),
            remaining_charge=remaining,
            energy=energy,
            balance=balance(self.rolls, self.pitches),
            lifetime=lifetime,
            depleted=depleted,
            final_pose=self.last_pose,
            descriptors=body_descriptors,
        )

    def _loop(self, recorder: Recorder | None) -> tuple[int, float, bool, str | None]:
        """The hot loop: step, drain the battery, sample the tilt, watch for exploits.

        Returns the steps run, the work demanded (J), whether the battery ran out and an
        exploit reason (or None).
        """
        s = self.settings
        client, body, joints = self.client, self.body, self.joints
        step_sim, joint_states = pb.stepSimulation, pb.getJointStates
        meter = make_meter(s.power)
        dt = s.timestep
        limit = s.capacity / dt  # the meter returns work / dt
        v_prev = [0.0] * len(joints)
        work = power = 0.0
        control_every, sample_every = s.control_every, s.sample_every
        next_control, next_sample = 0, sample_every
        steps_run = 0
        for step in range(s.steps):
            if step == next_control:
                next_control += control_every
                reason = self._check(self._joint_sum())
                if reason is not None:
                    return steps_run, work * dt, False, reason
                if recorder is not None:
                    self._record_control(recorder, step * dt, power, work * dt)
                self._command(step * dt)
            step_sim(physicsClientId=client)
            steps_run = step + 1
            if joints:
                self.states = states = joint_states(body, joints, physicsClientId=client)
                if recorder is None:
                    work += meter(states, v_prev)
                else:
                    power = meter(states, v_prev)  # work / dt of this step is its power
                    work += power
                    torques = [x[3] for x in states]
                    recorder.on_step(steps_run * dt, torques, list(v_prev), power * dt)
                if work >= limit:
                    return steps_run, work * dt, True, None
            if steps_run == next_sample:
                next_sample += sample_every
                self._sample()
        return steps_run, work * dt, False, None

    def _joint_sum(self) -> float:
        """Sum of the last joint velocities and torques: NaN if any of them is."""
        total: float = sum(x[1] + x[3] for x in self.states)
        return total

    def _sample(self) -> None:
        _, orientation = pb.getBasePositionAndOrientation(self.body, physicsClientId=self.client)
        roll, pitch, _ = pb.getEulerFromQuaternion(orientation)
        self.rolls.append(roll)
        self.pitches.append(pitch)

    def _record_control(self, recorder: Recorder, t: float, power: float, used: float) -> None:
        angles: list[float] = []
        if self.joints:
            states = pb.getJointStates(self.body, self.joints, physicsClientId=self.client)
            angles = [x[0] for x in states]
        charge = max(0.0, self.settings.capacity - used)
        recorder.on_control(t, self.client, self.body, self._pose(), angles, power, charge)
