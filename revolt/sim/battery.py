"""Battery accounting (paper section 2.2): pure functions, no simulator.

Each physics step a servo delivers mechanical power torque x angular velocity. The paper
counts only positive work, ``dC = sum_j max(0, M_j w_j) dt``; ``power="absolute"`` counts
``|M_j w_j| dt`` (braking too). The velocity is the mid-step one, ``(v_prev + v) / 2``:
the end-of-step velocity overstates positive work by O(dt), while the mid-step one
matches the change of kinetic energy.

The original code charged neither: at each controller update it drew |commanded
velocity| x |the joint's 3-D reaction torque| for the configured update period
(``PositionMotor::DoUpdate``, ``Battery::Update``), so holding a limb against gravity
costs even when nothing moves. That is ``power="original"`` (:func:`update_drain`).

``power="electrical"`` charges what a hobby servo draws from the battery instead
(:class:`ServoModel`, docs/FIDELITY.md): each servo is a DC motor behind its gearbox, on
a supply of ``V`` volts, with its constants at the output shaft. From the datasheet's
stall torque ``M_s`` and current ``I_s`` and no-load speed ``w_0``: winding resistance
``R = V / I_s``, torque constant ``k_t = M_s / I_s`` (N m / A), back-EMF constant
``k_e = V / w_0`` (V s / rad; ``k_t / k_e`` is the gearbox's efficiency). A servo
delivering torque ``M`` at the mid-step speed ``w`` draws the current ``I = M / k_t``
through a winding at ``R I + k_e w`` volts, so it takes from the supply

    P = min(V |I|, max(0, R I^2 + k_e I w))

copper losses ``R I^2`` included; a negative sum is power the motor would give back,
which the servo does not recover (0); and its driver cannot put more than the supply's
``V`` across the winding, so no more than ``V |I|`` is drawn (the datasheet's stall point,
``V I_s = R I_s^2``, is where the two meet). Holding a limb still against gravity
(``M != 0``, ``w = 0``) costs ``R I^2``. Every step, whatever happens, each servo's
electronics draw ``I_idle`` and the controller ``I_c``: ``V (n I_idle + I_c)`` for ``n``
servos. The step's energy is the sum over servos, then the idle power, times ``dt``.

:func:`electrical_split` divides what the electrical model draws over a run into idle,
holding (a servo whose mid-step speed is below ``HOLDING_SPEED``) and moving, from the
torques and velocities of any run, whatever measure charged it: a diagnostic.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from revolt.errors import ConfigError

Array = npt.NDArray[np.float64]

#: One joint state as PyBullet's ``getJointStates`` returns it:
#: (position, velocity, reaction forces, applied motor torque).
JointState = tuple[float, float, tuple[float, ...], float]

#: ``meter(states, v_prev) -> joules / dt``; updates ``v_prev`` in place.
Meter = Callable[[Sequence[JointState], list[float]], float]

#: How the simulation settings spell a :class:`ServoModel` field (``electrical_voltage``).
SETTINGS_PREFIX = "electrical_"

#: Each :class:`ServoModel` field's upper bound, unit and whether 0 is allowed.
_SERVO_BOUNDS: dict[str, tuple[float, str, bool]] = {
    "voltage": (100.0, "V", False),
    "stall_torque": (100.0, "N m", False),
    "stall_current": (100.0, "A", False),
    "no_load_speed": (10000.0, "rad/s", False),
    "idle_current": (10.0, "A", True),
    "controller_current": (10.0, "A", True),
}


@dataclass(frozen=True)
class ServoModel:
    """A hobby servo's electrical constants, for ``power="electrical"``.

    The defaults are an SG90-class 9 g, 1.8 kg cm servo at 4.8 V and an ATmega32U4-class
    controller (docs/FIDELITY.md says where each value comes from). Torque and speed are
    the output shaft's: the gearbox is folded into the constants.
    """

    voltage: float = 4.8  # V, the battery's
    stall_torque: float = 0.17658  # N m (1.8 kgf cm, the hinge's effort)
    stall_current: float = 0.65  # A at stall
    no_load_speed: float = math.pi / 3.0 / 0.1  # rad/s (0.1 s / 60 degrees)
    idle_current: float = 0.006  # A per servo, whatever it does
    controller_current: float = 0.010  # A, the core's microcontroller

    def __post_init__(self) -> None:
        for key, (high, unit, zero) in _SERVO_BOUNDS.items():
            value = getattr(self, key)
            number = isinstance(value, int | float) and not isinstance(value, bool)
            low_ok = number and (value >= 0.0 if zero else value > 0.0)
            if not (low_ok and math.isfinite(value) and value <= high):
                low = "[0" if zero else "(0"
                raise ConfigError(
                    key, f"must be a number in {low}, {high:g}] {unit} (got {value!r})"
                )

    @property
    def copper(self) -> float:
        """``R / k_t^2`` (W / (N m)^2): copper losses per squared torque."""
        torque_constant = self.stall_torque / self.stall_current
        return self.voltage / self.stall_current / (torque_constant * torque_constant)

    @property
    def emf(self) -> float:
        """``k_e / k_t``: the winding's power per unit of mechanical power."""
        return self.voltage / self.no_load_speed / (self.stall_torque / self.stall_current)

    @property
    def supply(self) -> float:
        """``V / k_t`` (W / (N m)): the most a torque can draw, at the supply's voltage."""
        return self.voltage / (self.stall_torque / self.stall_current)

    def idle_power(self, servos: int) -> float:
        """W drawn every step by the electronics of ``servos`` servos and the controller."""
        return self.voltage * (servos * self.idle_current + self.controller_current)


def servo_power(tau: float, speed: float, copper: float, emf: float, supply: float) -> float:
    """W one servo draws delivering ``tau`` N m at ``speed`` rad/s (``power="electrical"``).

    ``copper``, ``emf`` and ``supply`` are its :class:`ServoModel`'s. :func:`block_meter`
    computes the same numbers in the same order over arrays.
    """
    drawn = _winding_power(tau, speed, copper, emf)
    drawn = drawn if drawn > 0.0 else 0.0  # regenerated power is not recovered
    bound = supply * abs(tau)
    return drawn if drawn < bound else bound


def _winding_power(tau: Any, speed: Any, copper: float, emf: float) -> Any:
    """``R I^2 + k_e I w`` with ``I = tau / k_t``, for floats or arrays alike."""
    return tau * (copper * tau + emf * speed)


def step_work(
    torques: Sequence[float],
    v_prev: Sequence[float],
    v: Sequence[float],
    dt: float,
    power: str = "positive",
    servo: ServoModel | None = None,
) -> float:
    """Energy in J drawn by all servos over one step of ``dt`` seconds.

    ``torques`` are the motors' applied torques of the step, ``v_prev`` and ``v`` the joint
    velocities at its start and end; ``servo`` is the electrical model's constants (the
    defaults if None).
    """
    mode = _mode(power)
    if mode == "electrical":
        states = [(0.0, v1, (), tau) for tau, v1 in zip(torques, v, strict=True)]
        return make_meter(power, servo)(states, list(v_prev)) * dt
    total = 0.0
    for tau, v0, v1 in zip(torques, v_prev, v, strict=True):
        p = tau * (v0 + v1) * 0.5
        total += abs(p) if mode == "absolute" else max(0.0, p)
    return total * dt


def make_meter(power: str, servo: ServoModel | None = None) -> Meter:
    """The per-step form of :func:`step_work` used by the simulation's hot loop.

    It reads PyBullet joint-state tuples directly (no copies), returns the step's work
    divided by ``dt`` (the caller multiplies once) and stores the end velocities into
    ``v_prev`` for the next step. ``servo``: the electrical model (defaults if None).
    """
    mode = _mode(power)
    if mode == "electrical":
        return _electrical_meter(servo or ServoModel())
    if mode == "absolute":
        return _absolute_meter
    return _positive_meter


def _positive_meter(states: Sequence[JointState], v_prev: list[float]) -> float:
    total = 0.0
    for k, state in enumerate(states):
        v = state[1]
        p = state[3] * (v + v_prev[k])
        if p > 0.0:
            total += p
        v_prev[k] = v
    return total * 0.5


def _absolute_meter(states: Sequence[JointState], v_prev: list[float]) -> float:
    total = 0.0
    for k, state in enumerate(states):
        v = state[1]
        total += abs(state[3] * (v + v_prev[k]))
        v_prev[k] = v
    return total * 0.5


def _electrical_meter(servo: ServoModel) -> Meter:
    copper, emf, supply = servo.copper, servo.emf, servo.supply

    def meter(states: Sequence[JointState], v_prev: list[float]) -> float:
        total = 0.0
        for k, state in enumerate(states):
            v = state[1]
            total += servo_power(state[3], (v + v_prev[k]) * 0.5, copper, emf, supply)
            v_prev[k] = v
        return total + servo.idle_power(len(states))

    return meter


#: |mid-step joint speed| (rad/s) below which a servo counts as holding its joint still in
#: :func:`electrical_split`: about a hundredth of the servo's no-load speed, above the drift
#: of a hinge the servo holds against gravity (under 0.05 rad/s on both engines).
HOLDING_SPEED = 0.1


@dataclass(frozen=True)
class EnergySplit:
    """What the servos of one run draw under the electrical model, in three parts (J).

    ``idle``: the controller's and every servo's idle current, drawn whatever happens;
    ``holding``: drawn by servos whose mid-step speed was below ``threshold`` rad/s
    (torque at (nearly) zero speed: copper losses); ``moving``: the rest. The three add up
    to the energy the electrical measure demands over the same steps.
    """

    idle: float
    holding: float
    moving: float
    threshold: float = HOLDING_SPEED

    @property
    def total(self) -> float:
        return self.idle + self.holding + self.moving

    def shares(self) -> dict[str, float]:
        """Each part's share of the total (NaN for a run that drew nothing)."""
        total = self.total
        parts = {"idle": self.idle, "holding": self.holding, "moving": self.moving}
        return {key: value / total if total > 0.0 else math.nan for key, value in parts.items()}

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict: the parts (J), the total, the shares and the threshold."""
        shares = {f"{key}_share": value for key, value in self.shares().items()}
        parts = {"idle": self.idle, "holding": self.holding, "moving": self.moving}
        return {**parts, "total": self.total, **shares, "holding_speed": self.threshold}


def electrical_split(
    torques: Array,
    velocities: Array,
    dt: float,
    servo: ServoModel | None = None,
    threshold: float = HOLDING_SPEED,
) -> EnergySplit:
    """The electrical model's energy over a run, split into idle, holding and moving.

    ``torques`` and ``velocities`` have one row per physics step of ``dt`` s and one column
    per servo: the delivered torques (N m) and the joint velocities at the end of each step
    (rad/s), as recorders see them; the run starts at rest. Each servo's power is the
    meter's (:func:`servo_power` at the mid-step speed), so the parts add up to what
    ``power="electrical"`` charges for these steps (to rounding: the sums run in another
    order). A servo that holds nothing draws nothing, so "holding" is torque at low speed.
    """
    steps, servos = torques.shape
    before = np.zeros_like(velocities)
    before[1:] = velocities[:-1]
    speeds = (velocities + before) * 0.5
    servo = servo or ServoModel()
    with np.errstate(all="ignore"):  # a blown-up run is NaN throughout, as its meter is
        drawn = _electrical_block(servo, torques, speeds)
    still = np.abs(speeds) < threshold
    idle = servo.idle_power(servos) * steps * dt
    holding = float(drawn[still].sum()) * dt
    moving = float(drawn[~still].sum()) * dt
    return EnergySplit(idle, holding, moving, threshold)


def update_drain(
    commands: Sequence[float], reactions: Sequence[Sequence[float]], period: float
) -> float:
    """Energy in J the original charges at one controller update (``power="original"``).

    ``sum_j |commands[j]| x |reactions[j]| x period``: ``commands`` are the velocities
    (rad/s) the servos are commanded at the update, ``reactions`` the 3-D reaction
    torques (N m) across each hinge as the last physics step left them, ``period`` the
    configured update period, 1 / control_hz (0.125 s), which the original charged
    whatever the actual interval.
    """
    total = 0.0
    for command, (x, y, z) in zip(commands, reactions, strict=True):
        total += abs(command) * math.hypot(x, y, z)
    return total * period


def block_meter(
    power: str,
    torques: Array,
    velocities: Array,
    v_prev: Array,
    work: float,
    servo: ServoModel | None = None,
) -> tuple[Array, Array]:
    """:func:`make_meter`'s sums over a block of steps at once (one row per step).

    Each step's work / dt and the running total after it (starting from ``work``), added
    in the scalar meter's order (joint by joint, then step by step; a non-positive term
    adds 0.0, which changes no sum), so that both give the same bits. ``v_prev`` is the
    joint velocities before the block's first step.
    """
    mode, rows, servo = _mode(power), len(torques), servo or ServoModel()
    if torques.shape[1] == 0 and mode != "electrical":
        return np.zeros(rows), np.full(rows, work)
    before = np.vstack([v_prev[None], velocities[:-1]])
    with np.errstate(all="ignore"):  # a blown-up robot overflows; the checks catch it
        if mode == "electrical":
            drawn = _electrical_block(servo, torques, (velocities + before) * 0.5)
        else:
            p = torques * (velocities + before)
            drawn = np.abs(p) if mode == "absolute" else np.where(p > 0.0, p, 0.0)
    total = np.zeros(rows)
    for k in range(drawn.shape[1]):
        total += drawn[:, k]
    if mode == "electrical":
        total += servo.idle_power(drawn.shape[1])
    else:
        total *= 0.5
    return total, np.add.accumulate(np.concatenate(([work], total)))[1:]


def _electrical_block(servo: ServoModel, torques: Array, speeds: Array) -> Array:
    """:func:`servo_power` of every servo at every step."""
    drawn = _winding_power(torques, speeds, servo.copper, servo.emf)
    drawn = np.where(drawn > 0.0, drawn, 0.0)
    bound = servo.supply * np.abs(torques)
    result: Array = np.where(drawn < bound, drawn, bound)
    return result


def _mode(power: str) -> str:
    if power not in ("positive", "absolute", "electrical"):
        raise ConfigError(
            "power", f"must be 'positive', 'absolute' or 'electrical' (got {power!r})"
        )
    return power


def stored_settings(values: dict[str, Any]) -> dict[str, Any]:
    """Simulation settings as stored and hashed: the electrical constants only under
    ``power="electrical"``, the one measure that reads them.

    So the configs and job keys of every other measure are what they were before the
    constants existed, and a stored config without them means the defaults.
    """
    if values.get("power") == "electrical":
        return dict(values)
    return {key: value for key, value in values.items() if not key.startswith(SETTINGS_PREFIX)}


def discharge(capacity: float, work: float) -> tuple[float, float, bool]:
    """Energy used, remaining charge and depletion after ``work`` J was demanded.

    The battery cannot deliver more than it holds: the last step is cut at what was left,
    so ``energy + remaining == capacity`` and the remaining charge is never negative.
    """
    energy = min(capacity, max(0.0, work))
    return energy, capacity - energy, work >= capacity
