"""A robot's URDF compiled for MuJoCo: a free core, the servo model, the ground.

MuJoCo reads the URDF itself. It would weld the root link to the world, so the core gets a
free joint; links held by fixed joints are fused into one body per rigid part (PyBullet
merges them the same way), and the URDF ``effort`` becomes each hinge's force limit.

Servos (``SimSettings.servo``):

- ``velocity``, the original's servo: the hinge is pulled towards a commanded velocity with
  no more than its effort, like PyBullet's velocity motor (a constraint with a bounded
  impulse). A clamped velocity actuator cannot do this here: once its force saturates it
  acts explicitly, and a few grams of servo plate under 0.18 N m gain hundreds of rad/s in
  one 5 ms step, so it chatters. MuJoCo's dry friction is such a constraint, but it holds a
  velocity of zero. So each hinge gets a partner: a reference hinge on the world with a
  large rotor inertia, turning at the commanded velocity (set at every control step), and a
  tendon ``hinge - reference`` with friction loss equal to the effort. The friction holds
  the hinge at the reference's velocity unless that takes more than the effort, and the
  reference, far heavier than anything it drags, keeps its velocity. The torque the servo
  delivers is the friction force, read back from the reference's change of velocity.
  That is ``mujoco_reference = "per-joint"``; by default (``"shared"``) one reference turns
  at 1 rad/s for all servos and each tendon is scaled by its command
  (:func:`_add_shared_servos`), which spares the solver a degree of freedom per servo.
- ``position`` (revolt 0.1): a motor with back-EMF, joint damping ``effort / velocity``
  (stall torque = effort at rest, no-load speed = URDF velocity) and a position actuator of
  gain ``POSITION_BANDWIDTH`` x that damping, clamped to the effort. A position actuator
  with damping of its own and a force clamp diverges on these light links; joint damping is
  integrated implicitly. The delivered torque is the actuator force minus the damping
  torque at the end-of-step velocity (the implicit integrator applies it there).

The integrator is ``mujoco_integrator`` (:mod:`revolt.sim.mujoco_settings`) with MuJoCo's
default solver (Newton, pyramidal cone), the fastest of those tried. No force here depends
on velocity but the constraints and the position servo's joint damping (which Euler
integrates implicitly as well), so Euler and ``implicitfast`` take the same step up to
rounding, and Euler skips ``implicitfast``'s second factorisation. One thing differs:
Euler moves the velocities by the solver's accelerations, ``implicitfast`` by the forces
it settled on, so under Euler the velocity servo's torque read back from its reference
differs from the solver's friction force by the solver's residual (up to 1e-4 N m on a
step where the friction saturates, the energy by 2e-5 of itself; 1e-12 N m under
``implicitfast``).
"""

from __future__ import annotations

import logging
import xml.etree.ElementTree as ElementTree
from collections.abc import Sequence
from dataclasses import dataclass, field

import mujoco
import numpy as np
import numpy.typing as npt

from revolt.errors import RevoltError
from revolt.sim.episode import GRAVITY
from revolt.sim.mujoco_settings import MujocoSettings
from revolt.sim.mujoco_state import as_slice
from revolt.sim.settings import SimSettings
from revolt.sim.tasks import TaskSettings
from revolt.sim.terrain import add_to_mujoco, clearance

__all__ = [
    "POSITION_BANDWIDTH",
    "REFERENCE_INERTIA",
    "MujocoRobot",
    "Servo",
    "SharedCommand",
    "compile_robot",
    "servos",
]

Array = npt.NDArray[np.float64]
Index = npt.NDArray[np.intp]

#: Position gain of a position servo per unit of its damping (1/s): 20/s tracks the brain's
#: targets about as closely as PyBullet's position control does.
POSITION_BANDWIDTH = 20.0
#: Rotor inertia (kg m^2) of a velocity servo's reference hinge. Dragged by at most the
#: effort for a control period (0.18 N m x 0.125 s), it slows by 2e-4 rad/s; reading the
#: friction back from its change of velocity loses about 1e-11 N m to rounding.
REFERENCE_INERTIA = 100.0
#: The velocity servo's friction: the stiffest reference MuJoCo allows (a time constant of
#: two steps) and an impedance near 1, so the hinge is at the commanded velocity within a
#: step or two (PyBullet's motor within one).
_FRICTION_IMPEDANCE = (0.99, 0.999, 0.001, 0.5, 2.0)
#: Rotor inertia (kg m^2) of the shared reference: nine servos at their effort for a control
#: period change its 1 rad/s by 2e-5 (it is set back at every control step).
SHARED_REFERENCE_INERTIA = 1e4
_log = logging.getLogger(__name__)


def _quiet_warnings() -> None:
    """Send MuJoCo's warnings to the log instead of stdout and a MUJOCO_LOG.TXT file in
    the working directory: an unstable robot is an expected outcome (the exploit check
    marks it invalid), not news. A handler someone else installed is kept."""
    if mujoco.get_mju_user_warning() is None:
        mujoco.set_mju_user_warning(lambda message: _log.debug("MuJoCo: %s", message))


_quiet_warnings()  # every MuJoCo module of revolt imports this one

#: Collision bits. Robot geoms touch the ground; with self-collision they touch each other
#: too (MuJoCo skips parent-child pairs: parts joined by a hinge).
_GROUND_BIT = 1
_ROBOT_BIT = 2
_INTEGRATORS = {
    "euler": mujoco.mjtIntegrator.mjINT_EULER,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
}


@dataclass(frozen=True)
class Servo:
    """A hinge's limits from its URDF ``<limit>``: stall torque (N m), speed (rad/s)."""

    name: str
    effort: float
    velocity: float

    @property
    def damping(self) -> float:
        """Back-EMF damping of the position servo (N m s/rad): no torque at full speed."""
        return self.effort / self.velocity


@dataclass(frozen=True)
class MujocoRobot:
    """A robot compiled for MuJoCo and where an episode finds its parts.

    ``angles`` and ``dofs`` index ``qpos`` and ``qvel`` for each hinge in joint order;
    ``references`` index ``qvel`` for the velocity servos' reference hinges (empty for
    position servos; one for a shared reference) and ``reference_inertia`` is their
    diagonal of the mass matrix; with a shared reference, ``coefficients`` index
    ``wrap_prm`` for each servo tendon's reference coefficient (minus the command) and
    ``axes`` are the hinges' axes in their bodies' frames, where each hinge's torque sensor
    reads;
    ``damping`` is each hinge's joint damping (zero for velocity servos). ``start`` is the
    initial ``qpos``, ``core`` the core's body and ``centre`` its centre of mass in its frame.
    """

    model: mujoco.MjModel
    servo: str
    angles: Index
    dofs: Index
    references: Index
    reference_inertia: Array
    damping: Array
    start: Array
    core: int
    centre: tuple[float, float, float]
    shared: bool = False
    coefficients: Index = field(default_factory=lambda: np.zeros(0, dtype=np.intp))
    axes: Array = field(default_factory=lambda: np.zeros((0, 3)))

    @property
    def joints(self) -> int:
        """Number of hinges."""
        return len(self.dofs)

    @property
    def mass(self) -> float:
        """Total mass of the robot (kg); the reference hinges weigh nothing."""
        return float(np.sum(self.model.body_mass[self.model.body_rootid == self.core]))


class SharedCommand:
    """The velocity servos' command of one robot with a shared reference: its own model.

    Servo k's tendon is ``hinge - c_k x reference`` with ``c_k`` its command, and a fixed
    tendon's coefficients are the model's (``wrap_prm``): its Jacobian is constant, and no
    part of MuJoCo's data (controls, activations, velocities) enters it. Carrying the
    command in the data would need a reference per servo, a degree of freedom each, which
    is the other servo model (``per-joint``), not the same bits. So the command is written
    into the robot's own model before each period is stepped (:meth:`set`); an engine that
    steps many robots at once holds one of these per robot (MuJoCo's rollouts take a
    model per robot).
    """

    def __init__(self, robot: MujocoRobot) -> None:
        # The tendons wrap two joints each, so their reference coefficients are evenly
        # spaced: a view of them, made once, takes the command in place.
        weights, at = robot.model.wrap_prm, as_slice(robot.coefficients)
        self._weights: Array = weights[at] if isinstance(at, slice) else weights
        self._at: slice | Index = slice(None) if isinstance(at, slice) else at

    def set(self, command: Sequence[float]) -> None:
        """Write the command of the period about to start (rad/s, one per servo) as its
        tendons' weights on the reference (minus the command: ``hinge - c_k x reference``)."""
        self._weights[self._at] = [-c for c in command]


def servos(urdf: str) -> list[Servo]:
    """The revolute joints of ``urdf`` in joint order (``joint0``, ``joint1``, ...)."""
    try:
        root = ElementTree.fromstring(urdf)
    except ElementTree.ParseError as exc:
        raise RevoltError(f"the robot's URDF is not well-formed XML ({exc})") from None
    named: dict[int, Servo] = {}
    for joint in root.iter("joint"):
        if joint.get("type") != "revolute":
            continue
        name = joint.get("name", "")
        if not (name.startswith("joint") and name[5:].isdigit()):
            raise RevoltError(f"URDF revolute joint {name!r} is not named jointN")
        limit = joint.find("limit")
        effort = float(limit.get("effort", "0")) if limit is not None else 0.0
        velocity = float(limit.get("velocity", "0")) if limit is not None else 0.0
        if not (effort > 0.0 and velocity > 0.0):
            raise RevoltError(f"URDF joint {name!r} needs a positive effort and velocity")
        named[int(name[5:])] = Servo(name, effort, velocity)
    if sorted(named) != list(range(len(named))):
        raise RevoltError(f"URDF revolute joints are not joint0..joint{len(named) - 1}")
    return [named[k] for k in range(len(named))]


def compile_robot(
    urdf: str, settings: SimSettings, visual: bool = False, task: TaskSettings | None = None
) -> MujocoRobot:
    """Compile ``urdf`` with a free core, the settings' servos, physics and ground.

    ``visual`` adds what only a picture needs (a light, a checkered ground, a larger
    offscreen buffer); the bodies, joints and dynamics are the same either way. ``task``
    brings its rough terrain (:mod:`revolt.sim.terrain`), and the robot is lifted to
    clear it.
    """
    hinges = servos(urdf)
    spec = _spec(urdf)
    _set_physics(spec, settings)
    _set_contacts(spec, settings)
    lift = 0.0
    if task is not None and task.rough:
        add_to_mujoco(spec, task, _ground_attributes(spec))
        lift = clearance(task, urdf)
    if _shared(settings):
        _add_shared_servos(spec, hinges, settings.timestep)
    else:
        for index, servo in enumerate(hinges):
            if settings.servo == "velocity":
                _add_velocity_servo(spec, index, servo, settings.timestep)
            else:
                _add_position_servo(spec, index, servo)
    if visual:
        _add_visuals(spec)
    try:
        model = spec.compile()
    except ValueError as exc:
        raise RevoltError(f"MuJoCo could not compile the robot: {exc}") from None
    return _robot(model, hinges, settings, lift)


def _ground_attributes(spec: mujoco.MjSpec) -> dict[str, object]:
    """What the terrain shares with the ground plane: friction, contact bits, colour."""
    ground = spec.geom("ground")
    return {
        "friction": tuple(ground.friction),
        "contype": ground.contype,
        "conaffinity": ground.conaffinity,
        "rgba": (0.6, 0.55, 0.45, 1.0),
    }


def _shared(settings: SimSettings) -> bool:
    reference = settings.section(MujocoSettings).reference
    return settings.servo == "velocity" and reference == "shared"


def _robot(
    model: mujoco.MjModel, hinges: list[Servo], settings: SimSettings, lift: float = 0.0
) -> MujocoRobot:
    ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, s.name) for s in hinges]
    references = []
    shared = _shared(settings) and bool(hinges)
    if shared:
        joint = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "reference")
        references.append(model.jnt_dofadr[joint])
    elif settings.servo == "velocity":
        for index in range(len(hinges)):
            joint = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"reference{index}")
            references.append(model.jnt_dofadr[joint])
    # Each servo tendon wraps its hinge first, then the shared reference.
    coefficients = [model.tendon_adr[k] + 1 for k in range(len(hinges))] if shared else []
    damping = [s.damping if settings.servo == "position" else 0.0 for s in hinges]
    core = int(model.jnt_bodyid[0])  # the free joint, added first
    return MujocoRobot(
        model=model,
        servo=settings.servo,
        angles=np.array([model.jnt_qposadr[i] for i in ids], dtype=np.intp),
        dofs=np.array([model.jnt_dofadr[i] for i in ids], dtype=np.intp),
        references=np.array(references, dtype=np.intp),
        # A reference hinge's inertia never changes: the diagonal MuJoCo computed at load.
        reference_inertia=np.array(model.dof_M0[references], dtype=np.float64),
        damping=np.array(damping, dtype=np.float64),
        start=_start_qpos(model, core, settings.drop_height + lift),
        core=core,
        centre=tuple(float(v) for v in model.body_ipos[core]),  # type: ignore[arg-type]
        shared=shared,
        coefficients=np.array(coefficients, dtype=np.intp),
        axes=np.array([model.jnt_axis[i] for i in ids], dtype=np.float64).reshape(-1, 3),
    )


def _spec(urdf: str) -> mujoco.MjSpec:
    try:
        spec = mujoco.MjSpec.from_string(urdf)
    except ValueError as exc:
        raise RevoltError(f"MuJoCo could not read the robot's URDF: {exc}") from None
    core = spec.worldbody.first_body()
    if core is None:
        raise RevoltError("the robot's URDF has no links")
    core.add_freejoint()
    return spec


def _set_physics(spec: mujoco.MjSpec, settings: SimSettings) -> None:
    """Step, gravity and integrator.

    Auto-reset is off so that a blown-up state stays NaN and the exploit check sees it
    (MuJoCo would otherwise silently put the robot back at its start). Stages the model
    has nothing for are switched off, since MuJoCo would still walk through them every
    step: equality constraints and springs, and for velocity servos actuators, damping
    and sensors too (sensors unless one reference is shared).

    Islands are off: the servos' tendons tie every hinge to its reference, so a robot is
    always one island, and finding it anew at every step is work for nothing (the same
    bits either way; docs/ENGINES.md has what it cost).
    """
    option = spec.option
    option.timestep = settings.timestep
    option.gravity = (0.0, 0.0, GRAVITY)
    option.integrator = _INTEGRATORS[settings.section(MujocoSettings).integrator]
    option.disableflags |= mujoco.mjtDisableBit.mjDSBL_AUTORESET.value
    unused = ["mjDSBL_EQUALITY", "mjDSBL_SPRING", "mjDSBL_ISLAND"]
    if settings.servo == "velocity":
        unused += ["mjDSBL_ACTUATION", "mjDSBL_DAMPER"]
        if not _shared(settings):  # a shared reference reads its torques from sensors
            unused.append("mjDSBL_SENSOR")
    for flag in unused:
        option.disableflags |= getattr(mujoco.mjtDisableBit, flag).value


def _set_contacts(spec: mujoco.MjSpec, settings: SimSettings) -> None:
    """Ground plane and robot geoms with the settings' friction.

    MuJoCo takes the larger of two geoms' coefficients, so a contact has ``friction``
    itself. Without self-collision robot geoms touch only the ground (revolt 0.1).
    """
    friction = settings.friction
    affinity = _GROUND_BIT | (_ROBOT_BIT if settings.self_collision else 0)
    for geom in spec.geoms:
        geom.friction[0] = friction
        geom.contype = _ROBOT_BIT
        geom.conaffinity = affinity
    spec.worldbody.add_geom(
        name="ground",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=(0.0, 0.0, 1.0),
        friction=(friction, 0.005, 0.0001),
        contype=_GROUND_BIT,
        conaffinity=_ROBOT_BIT,
        rgba=(0.75, 0.75, 0.75, 1.0),
    )


def _add_velocity_servo(spec: mujoco.MjSpec, index: int, servo: Servo, timestep: float) -> None:
    """A reference hinge on the world and a friction tendon tying the hinge to it."""
    _add_reference(spec, f"reference{index}", REFERENCE_INERTIA)
    _add_servo_tendon(spec, index, servo, timestep, f"reference{index}", -1.0)


def _add_shared_servos(spec: mujoco.MjSpec, hinges: list[Servo], timestep: float) -> None:
    """One reference hinge for all servos, a friction tendon and a torque sensor each.

    The reference turns at 1 rad/s; servo k's tendon is ``hinge - c_k x reference`` with
    ``c_k`` its command, set at every control step, so its friction holds the hinge at
    ``c_k`` rad/s unless that takes more than the effort, as a reference per servo does.
    The servos' reactions all land on the one reference, so a servo's torque is read from
    a torque sensor where its hinge turns (its axial part, less the hinge's limit force).
    That reading follows the accelerations the solver settled on, which differ from its
    friction force by its residual: on a step where a servo's friction saturates, up to
    1e-3 N m (under 1% of the effort), and 5e-5 of the energy.
    """
    if not hinges:
        return
    _add_reference(spec, "reference", SHARED_REFERENCE_INERTIA)
    for index, servo in enumerate(hinges):
        _add_servo_tendon(spec, index, servo, timestep, "reference", 0.0)
        joint = spec.joint(servo.name)
        joint.parent.add_site(name=f"hinge{index}", pos=joint.pos)
        spec.add_sensor(
            name=f"torque{index}",
            type=mujoco.mjtSensor.mjSENS_TORQUE,
            objtype=mujoco.mjtObj.mjOBJ_SITE,
            objname=f"hinge{index}",
        )
        spec.add_sensor(
            name=f"limit{index}",
            type=mujoco.mjtSensor.mjSENS_JOINTLIMITFRC,
            objtype=mujoco.mjtObj.mjOBJ_JOINT,
            objname=servo.name,
        )


def _add_reference(spec: mujoco.MjSpec, name: str, inertia: float) -> None:
    """A reference hinge on the world with rotor inertia ``inertia`` (kg m^2)."""
    # A body with a dof needs some mass; this one has no geoms and sits on its own axis,
    # so gravity gives it no torque and nothing touches it.
    body = spec.worldbody.add_body(name=name, mass=1e-6, inertia=(1e-9,) * 3)
    body.add_joint(
        name=name, type=mujoco.mjtJoint.mjJNT_HINGE, axis=(0.0, 0.0, 1.0), armature=inertia
    )


def _add_servo_tendon(
    spec: mujoco.MjSpec, index: int, servo: Servo, timestep: float, reference: str, weight: float
) -> None:
    """Tendon ``hinge + weight x reference`` with the servo's effort as friction loss (a
    shared reference's weight is minus the command, written at every control step)."""
    tendon = spec.add_tendon(name=f"servo{index}", frictionloss=servo.effort)
    tendon.solref_friction = (2.0 * timestep, 1.0)
    tendon.solimp_friction = _FRICTION_IMPEDANCE
    tendon.wrap_joint(servo.name, 1.0)
    tendon.wrap_joint(reference, weight)


def _add_position_servo(spec: mujoco.MjSpec, index: int, servo: Servo) -> None:
    """Damping on the hinge, a clamped position actuator on it, a force sensor."""
    spec.joint(servo.name).damping = (servo.damping, 0.0, 0.0)  # linear term only
    actuator = spec.add_actuator(
        name=f"servo{index}", target=servo.name, trntype=mujoco.mjtTrn.mjTRN_JOINT
    )
    actuator.set_to_position(kp=POSITION_BANDWIDTH * servo.damping)
    actuator.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
    actuator.forcerange = (-servo.effort, servo.effort)
    spec.add_sensor(
        name=f"force{index}",
        type=mujoco.mjtSensor.mjSENS_ACTUATORFRC,
        objtype=mujoco.mjtObj.mjOBJ_ACTUATOR,
        objname=actuator.name,
    )


def _add_visuals(spec: mujoco.MjSpec) -> None:
    """A light above, a checkered ground, PyBullet's field of view, room for large frames."""
    spec.compiler.discardvisual = False  # URDF's default would drop the ground's material
    spec.visual.global_.fovy = 60.0
    spec.visual.global_.offwidth = 1920
    spec.visual.global_.offheight = 1080
    spec.worldbody.add_light(pos=(0.0, 0.0, 3.0), dir=(0.0, 0.0, -1.0), diffuse=(0.7,) * 3)
    spec.add_texture(
        name="ground",
        type=mujoco.mjtTexture.mjTEXTURE_2D,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
        rgb1=(0.8, 0.8, 0.8),
        rgb2=(0.6, 0.6, 0.6),
        width=64,
        height=64,
    )
    material = spec.add_material(name="ground", texrepeat=(20.0, 20.0))
    textures = list(material.textures)
    textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "ground"
    material.textures = textures
    ground = spec.geom("ground")
    ground.material = "ground"
    ground.rgba = (0.5, 0.5, 0.5, 1.0)  # MuJoCo's default: the material's colours show
    ground.size = (5.0, 5.0, 1.0)  # the texture needs a finite plane to repeat over


def _start_qpos(model: mujoco.MjModel, core: int, drop_height: float) -> Array:
    """The initial ``qpos``: core at the origin, lowest robot point at ``drop_height``."""
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    robot = model.body_rootid[model.geom_bodyid] == core  # every geom but the ground
    qpos: Array = np.array(model.qpos0, dtype=np.float64)
    if not robot.any():
        return qpos
    vertical = data.geom_xmat[robot].reshape(-1, 3, 3)[:, 2]  # each box's axes' z parts
    centre, half = model.geom_aabb[robot, :3], model.geom_aabb[robot, 3:]
    bottoms = data.geom_xpos[robot, 2] + np.sum(vertical * centre - np.abs(vertical) * half, 1)
    qpos[2] += drop_height - float(bottoms.min())
    return qpos
