"""The MuJoCo engine: PyBullet's episode, battery, measures and checks on MuJoCo physics.

An episode has the semantics of :mod:`revolt.sim.pybullet_engine`: the robot starts at
the origin, unrotated, its lowest point ``drop_height`` above the ground; every
``control_every`` steps the exploit checks run and the brain's targets at ``t = step * dt``
go to the servos; the battery drains by the delivered torques at the mid-step velocity
(:func:`revolt.sim.battery.block_meter`: the same numbers as PyBullet's per-step meter)
and stops the run on the step it runs dry; the core's
tilt is sampled every ``sample_every`` steps. The model is :mod:`revolt.sim.mujoco_model`.

Speed. Python at every physics step would cost as much as the physics, so each control
period is stepped in C by ``mujoco.rollout`` (one call, the command fixed for the period)
and its states are kept; the meter, the checks and the samples then run in numpy over a
block of periods (long blocks while the battery is far from running dry, short ones near
its end). What happens before the battery runs dry does not depend on what comes after,
so a block simulated past that step ends the run on the same step as stepping one at a
time (``stepped=True``, the reference the tests hold the fast path to), whatever the
block's size. Each period's check and command work in plain floats, from one conversion
of the state: on a robot's few joints numpy's cost per call is more than the arithmetic.
MuJoCo's profiling timers are off while an episode runs (:mod:`revolt.sim.mujoco_timers`).

Determinism: MuJoCo runs single-threaded here, the rollout and ``mj_step`` compute the
same states, and the meter adds the same numbers in the same order whatever the block, so
results are bit-identical across processes, between the two paths and with or without a
recorder (recorders are told about each block's steps after it is simulated, through a
scene that shows the state of the step being reported).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import mujoco
import numpy as np
import numpy.typing as npt
from mujoco import rollout

from revolt.measures import Measures, Pose
from revolt.sim.battery import block_meter, update_drain
from revolt.sim.episode import End, Targets, Tilts, Watch, outcome, roll_pitch, servo_velocity_list
from revolt.sim.job import Job, refused
from revolt.sim.mujoco_model import MujocoRobot, SharedCommand, compile_robot
from revolt.sim.mujoco_scene import MujocoScene, core_pose, pose_of
from revolt.sim.mujoco_state import places
from revolt.sim.mujoco_timers import timers_off
from revolt.sim.recording import ControlState, Recorder

__all__ = [
    "LONG_BLOCK_MARGIN",
    "MUJOCO",
    "PERIODS_PER_BLOCK",
    "PERIODS_PER_LONG_BLOCK",
    "MujocoEngine",
    "simulate_mujoco",
]

Array = npt.NDArray[np.float64]

#: Control periods simulated before the meter and checks run over them: enough that numpy's
#: per-call cost vanishes, few enough that little is simulated past the end of a run.
PERIODS_PER_BLOCK = 8
#: The periods of a block while the battery is far from running dry (fewer numpy calls).
PERIODS_PER_LONG_BLOCK = 32
#: How many long blocks the battery must still hold, at its mean drain so far, for one.
LONG_BLOCK_MARGIN = 4.0

_STATE = mujoco.mjtState.mjSTATE_FULLPHYSICS.value

_roller: Any = None


def _rollout() -> Any:
    """This process's rollout runner (no threads: one robot at a time, deterministic)."""
    global _roller
    if _roller is None:
        _roller = rollout.Rollout(nthread=0)
    return _roller


class MujocoEngine:
    """MuJoCo: a model compiled per robot, control periods stepped by rollouts."""

    name = "mujoco"

    def run(self, jobs: Sequence[Job]) -> list[Measures]:
        """Simulate each job in this process."""
        return [simulate_mujoco(job) for job in jobs]

    def run_recorded(self, job: Job, recorder: Recorder) -> Measures:
        """Simulate one job with a recorder watching (the same measures as :meth:`run`)."""
        return simulate_mujoco(job, recorder)

    def warm_up(self) -> None:
        """Load MuJoCo and its rollout runner."""
        _rollout()


MUJOCO = MujocoEngine()


def simulate_mujoco(
    job: Job, recorder: Recorder | None = None, *, stepped: bool = False
) -> Measures:
    """Simulate one job in MuJoCo; ``stepped`` steps in Python, one ``mj_step`` at a time
    (the reference for the rollouts: the measures must be the same bits)."""
    refusal = refused(job)
    if refusal is not None:
        return refusal
    robot = compile_robot(job.urdf, job.settings, task=job.task)
    episode = _Episode(robot, job, recorder, stepped)
    try:
        with timers_off():
            return episode.run()
    finally:
        episode.close()


@dataclass
class _Block:
    """Control periods simulated in a row, starting at step ``first``.

    Row ``r`` of the episode's buffers is the state after step ``first + r``; period ``p``
    starts at row ``p * control_every``, after a check of the state ``before[p]`` (kept
    for a recorder) that found the core at ``poses[p]``; ``commands[p]`` says whether its
    command was finite. ``reason`` is an exploit found by the check after the last period
    simulated (the run ends there).
    """

    first: int
    rows: int = 0
    before: list[Array] = field(default_factory=list)
    poses: list[Pose] = field(default_factory=list)
    commands: list[bool] = field(default_factory=list)
    reason: str | None = None


#: One period of a block: its first row, its steps, and the views of the buffers its
#: rollout fills (states, sensor readings, controls).
_Period = tuple[int, int, Array, Array, Array]


class _Episode:
    """One run's state: the data, the buffers of a block, the battery and the samples."""

    def __init__(
        self, robot: MujocoRobot, job: Job, recorder: Recorder | None, stepped: bool
    ) -> None:
        s = job.settings
        self.robot, self.settings, self.recorder, self.stepped = robot, s, recorder, stepped
        self.task = job.task
        self.targets = Targets(job.brain, s, robot.joints)
        model = robot.model
        self.data = mujoco.MjData(model)
        self.state = np.empty(mujoco.mj_stateSize(model, _STATE))
        self.data.qpos[:] = robot.start
        mujoco.mj_getState(model, self.data, self.state, _STATE)
        self.warmstart = np.zeros(model.nv)
        self.at = places(robot)
        # The settings compute these on every access; the loop asks for them every period.
        self.steps, self.every, self.sample_every = s.steps, s.control_every, s.sample_every
        self.position, self.original = robot.servo == "position", s.power == "original"
        self.dry = s.capacity / s.timestep  # the work (J / dt) that empties the battery
        self.gain, self.top = s.servo_gain, s.servo_speed
        self._buffers(robot)
        self.v_prev = np.zeros(robot.joints)  # joint velocities after the last step
        self.work = 0.0  # J / dt, as PyBullet's loop counts it
        self.power = 0.0  # the last step's work / dt, for the recorder
        self.servo = s.servo_model  # the electrical measure's constants
        self.commanded = True  # whether the last command was finite
        self.start = core_pose(robot.centre, robot.start)
        self.watch = Watch(s, self.start)
        self.tilts = Tilts()
        # With a shared reference, the velocity servos' command is the robot's own state,
        # written into its model before each period is stepped (:meth:`_command`).
        self.servo_command = SharedCommand(robot)
        self.scene = MujocoScene(robot, job.urdf, s, job.task) if recorder is not None else None

    def _buffers(self, robot: MujocoRobot) -> None:
        """A block's buffers, and the rollout's arguments: made once, as it is called
        every control period."""
        self.longest = max(PERIODS_PER_BLOCK, PERIODS_PER_LONG_BLOCK)
        model, rows = robot.model, self.longest * self.every
        self.states = np.empty((rows, len(self.state)))
        self.sensors = np.empty((rows, model.nsensordata))
        self.controls = np.zeros((rows, model.nu))
        self.reference_before = np.empty((rows, len(robot.references)))  # commands, per period
        # power="original": each period's commands; the hinges' torques after the last step
        self.update_commands = np.zeros((self.longest, robot.joints))
        self.reaction = np.zeros((robot.joints, 3))
        self.models, self.datas = [model], [self.data]
        self.state_in, self.warmstart_in = self.state[None], self.warmstart[None]
        self.data_warmstart = self.data.qacc_warmstart  # the data makes a new view per access
        self.roll = _rollout().rollout
        self.plans: dict[int, list[_Period]] = {}

    def close(self) -> None:
        if self.scene is not None:
            self.scene.close()

    # -- the run ---------------------------------------------------------------------------

    def run(self) -> Measures:
        """Simulate block after block, then turn what happened into measures."""
        s = self.settings
        first, end = 0, None
        while end is None and first < s.steps:
            block = self._simulate(first)
            end = self._consume(block)
            first += block.rows
        if end is None:
            end = End(s.steps, self.work, False, None)
        return self._measures(end)

    def _measures(self, end: End) -> Measures:
        """The final check, then the measures (``end.work`` is in J / dt here)."""
        s = self.settings
        reason = end.reason
        final = self.state[self.at.qpos]
        if reason is None:
            reason, pose = self._check(self.state.tolist(), self.commanded)
            if reason is None:
                self.watch.last_pose = pose
        if self.scene is not None:
            self.scene.show(final.copy())
        done = End(end.steps, end.work * s.timestep, end.depleted, reason)
        return outcome(
            s, self.start, self.watch, self.tilts, done, lambda: self._sample(final), self.task
        )

    def _check(self, state: list[float], commanded: bool) -> tuple[str | None, Pose]:
        """An exploit reason for a state (as plain floats: one conversion, then cheap
        reads), or None, and the core's pose in it.

        Non-finite velocities anywhere (their sum is then NaN or infinite), or a command
        that was not finite, show the physics broke.
        """
        qvel = state[self.at.qvel]
        pose = pose_of(self.robot.centre, state[self.at.free])
        return self.watch.judge(pose, qvel[:3], sum(qvel), commanded), pose

    # -- simulating a block ----------------------------------------------------------------

    def _simulate(self, first: int) -> _Block:
        """A block of periods from step ``first`` (:meth:`_periods`), each checked first.

        Which checks count (and so the last sane pose) is settled by :meth:`_consume`,
        once it is known on which step the run ends.
        """
        block = _Block(first)
        state, recorder = self.state, self.recorder
        for row, n, states, sensors, controls in self._plan(first, self._periods(first)):
            values = state.tolist()  # one conversion, then cheap reads
            reason, pose = self._check(values, self.commanded)
            if reason is not None:
                block.reason = reason
                break
            if recorder is not None:  # only a recorder looks at them again
                block.before.append(state.copy())
            block.poses.append(pose)
            self._command(first + row, row, n, values)
            block.commands.append(self.commanded)
            self._advance(n, states, sensors, controls)
            block.rows = row + n
        return block

    def _periods(self, first: int) -> int:
        """How many periods the block from step ``first`` simulates: long blocks while the
        battery, drained at its mean rate so far, would outlast several of them, short
        ones before (nothing is known yet) and near the end, where a block runs past the
        step the battery runs dry and that simulation is thrown away."""
        if first == 0:
            return PERIODS_PER_BLOCK
        left, rate = self.dry - self.work, self.work / first  # J / dt, and per step
        long_steps = PERIODS_PER_LONG_BLOCK * self.every
        if left > LONG_BLOCK_MARGIN * long_steps * rate:
            return PERIODS_PER_LONG_BLOCK
        return PERIODS_PER_BLOCK

    def _plan(self, first: int, periods: int) -> list[_Period]:
        """The ``periods`` periods of the block from step ``first`` (the same for every
        block of that size but a run's last, so each is made once)."""
        left = min(self.steps - first, periods * self.every)
        plan = self.plans.get(left)
        if plan is None:
            plan = []
            for row in range(0, left, self.every):
                end = min(row + self.every, left)
                views = (self.states[None, row:end], self.sensors[None, row:end])
                plan.append((row, end - row, *views, self.controls[None, row:end]))
            self.plans[left] = plan
        return plan

    def _command(self, step: int, row: int, n: int, state: list[float]) -> None:
        """Set the servos' command for the period of ``n`` steps starting at ``step``, from
        ``state`` (``self.state`` in plain floats)."""
        wanted, self.commanded = self.targets.listed(step)
        if self.position:
            self.controls[row : row + n] = wanted
            return
        angles = [state[i] for i in self.at.angle_at]
        command = servo_velocity_list(wanted, angles, self.gain, self.top)
        if self.original:
            self.update_commands[row // self.every] = command
        if self.robot.shared:  # one reference turns at 1 rad/s, each tendon scaled by its command
            self.servo_command.set(command)
            self.state[self.at.reference] = 1.0
            return
        self.state[self.at.references] = command
        self.reference_before[row] = command

    def _advance(self, n: int, states: Array, sensors: Array, controls: Array) -> None:
        """Step ``n`` times from ``self.state`` into the period's views of the buffers."""
        if self.stepped or not self._rolled_out(states, sensors, controls, n):
            _step_by_hand(
                self.robot.model, self.data, self.state, self.warmstart,
                controls[0], states[0], sensors[0],
            )  # fmt: skip
        self.state[:] = states[0, -1]
        self.warmstart[:] = self.data_warmstart

    def _rolled_out(self, states: Array, sensors: Array, controls: Array, n: int) -> bool:
        """One rollout of ``n`` steps into ``states[0]``; False if it stopped at one of
        MuJoCo's warnings.

        A stopped rollout repeats the state it stopped in to the end, so time no longer
        advances there (a warning raised on the very last step stops nothing).
        """
        self.roll(
            self.models, self.datas, self.state_in, controls, nstep=n,
            initial_warmstart=self.warmstart_in, state=states, sensordata=sensors,
            skip_checks=True,
        )  # fmt: skip
        last = states[0, -2, 0] if n > 1 else self.state[0]
        return bool(states[0, -1, 0] > last)

    # -- reading a block -------------------------------------------------------------------

    def _consume(self, block: _Block) -> End | None:
        """Meter, checks, samples and recorder over a block; how the run ended, if it did."""
        s = self.settings
        torques, velocities = self._delivered(block.rows)
        original = s.power == "original"
        if original:
            drawn, work = self._original_drain(block.rows)
        else:
            drawn, work = self._meter(torques, velocities)
        dry = np.flatnonzero(work >= self.dry)
        rows = int(dry[0]) + 1 if dry.size else block.rows
        periods = -(-rows // s.control_every)  # the periods that started before the end
        if periods:
            self.watch.last_pose = block.poses[periods - 1]
        if self.recorder is not None:
            self._record(block, rows, torques, velocities, drawn, work)
        self._take_samples(block, rows, dry.size > 0)
        if rows:
            self.work = float(work[rows - 1])
            self.v_prev = velocities[rows - 1].copy()
            if original:  # the hinges' torque sensors (3 of each servo's 4 readings)
                self.reaction = self.sensors[rows - 1].reshape(-1, 4)[:, :3].copy()
            self.state[:] = self.states[rows - 1]
            self.commanded = block.commands[periods - 1]
        steps = block.first + rows
        if dry.size:
            return End(steps, self.work, True, None)
        if block.reason is not None:
            return End(steps, self.work, False, block.reason)
        return None

    def _delivered(self, rows: int) -> tuple[Array, Array]:
        """Each step's delivered torques and end-of-step joint velocities, per joint."""
        robot, dt = self.robot, self.settings.timestep
        states = self.states[:rows]
        velocities = states[:, self.at.velocities]
        with np.errstate(all="ignore"):
            if robot.servo == "position":
                torques = self.sensors[:rows, : robot.joints] - robot.damping * velocities
            elif robot.shared:
                # Per servo: its hinge's torque sensor (3 values) and limit force (1). The
                # sensor's axial part is the servo's torque plus the limit's, which pushes
                # down from the upper bound and up from the lower (the ranges straddle 0).
                readings = self.sensors[:rows].reshape(rows, robot.joints, 4)
                axial = readings[:, :, 0] * robot.axes[:, 0]
                axial += readings[:, :, 1] * robot.axes[:, 1]
                axial += readings[:, :, 2] * robot.axes[:, 2]
                torques = axial + np.sign(states[:, self.at.angles]) * readings[:, :, 3]
            else:
                # The tendon's friction is the only force on a reference hinge; a period's
                # first step starts from the commanded velocity, the others where the last
                # step ended.
                after = states[:, self.at.references]
                before = np.empty_like(after)
                before[1:] = after[:-1]
                every = self.settings.control_every
                before[::every] = self.reference_before[:rows:every]
                torques = -robot.reference_inertia * (after - before) / dt
        return torques, velocities

    def _meter(self, torques: Array, velocities: Array) -> tuple[Array, Array]:
        """Each step's work / dt and the running total after it."""
        power, servo = self.settings.power, self.servo
        return block_meter(power, torques, velocities, self.v_prev, self.work, servo)

    def _original_drain(self, rows: int) -> tuple[Array, Array]:
        """:meth:`_meter`'s result for ``power="original"``: each period's charge (work /
        dt) on its first step, from its commands and the torques the step before left."""
        s = self.settings
        period = 1.0 / s.control_hz
        torques = self.sensors[:rows].reshape(rows, self.robot.joints, 4)[:, :, :3]
        drawn = np.zeros(rows)
        for index, first in enumerate(range(0, rows, self.every)):
            before = self.reaction if first == 0 else torques[first - 1]
            commands = self.update_commands[index].tolist()
            drawn[first] = update_drain(commands, before.tolist(), period) / s.timestep
        return drawn, np.add.accumulate(np.concatenate(([self.work], drawn)))[1:]

    def _take_samples(self, block: _Block, rows: int, depleted: bool) -> None:
        """The core's roll and pitch after every ``sample_every``-th step; the step that
        ran the battery dry takes none (PyBullet's loop stops before sampling it)."""
        every = self.sample_every
        last = rows - 1 if depleted else rows
        quaternion = self.at.quaternion  # w first
        quaternions = self.states[every - 1 - block.first % every : last : every, quaternion]
        for w, x, y, z in quaternions.tolist():
            self.tilts.add(*roll_pitch(x, y, z, w))

    def _sample(self, qpos: Array) -> None:
        w, x, y, z = qpos[3:7].tolist()  # MuJoCo's quaternions put w first
        self.tilts.add(*roll_pitch(x, y, z, w))

    def _record(
        self, block: _Block, rows: int, torques: Array, velocities: Array, drawn: Array, work: Array
    ) -> None:
        """Tell the recorder about the block's first ``rows`` steps, as PyBullet's loop does."""
        recorder, scene, s = self.recorder, self.scene, self.settings
        assert recorder is not None and scene is not None
        dt = s.timestep
        for row in range(rows):
            if row % s.control_every == 0:
                qpos = block.before[row // s.control_every][self.at.qpos]
                scene.show(qpos)
                used = (self.work if row == 0 else float(work[row - 1])) * dt
                t = (block.first + row) * dt
                state = ControlState(
                    t,
                    scene.core_pose(),
                    scene.joint_angles(),
                    self.power,
                    max(0.0, s.capacity - used),
                )
                recorder.on_control(state, scene)
            if self.robot.joints or s.power == "electrical":  # as PyBullet's loop meters
                scene.show(self.states[row, self.at.qpos])
                self.power = float(drawn[row])
                recorder.on_step(
                    (block.first + row + 1) * dt,
                    torques[row].tolist(),
                    velocities[row].tolist(),
                    self.power * dt,
                )


def _step_by_hand(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    state0: Array,
    warmstart: Array,
    controls: Array,
    states: Array,
    sensors: Array,
) -> None:
    """What a rollout does, one ``mj_step`` at a time (and on through MuJoCo's warnings)."""
    mujoco.mj_setState(model, data, state0, _STATE)
    data.qacc_warmstart[:] = warmstart
    for row, control in enumerate(controls):
        data.ctrl[:] = control
        mujoco.mj_step(model, data)
        mujoco.mj_getState(model, data, states[row], _STATE)
        sensors[row] = data.sensordata
