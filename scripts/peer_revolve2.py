"""The Revolve2 side of the peer comparison; runs in the Revolve2 environment, never in
revolt's (``scripts/peer.py`` starts it and talks to it, one JSON object a line).

First line in: the settings, the module geometry and every robot as ``scripts/peer.py``
describes it. Each robot is built once with Revolve2's base modules sized and placed as
revolt's RoboGen layout places them, and its hinge axes and anchors in the compiled MuJoCo
model are checked against revolt's; then the answer is ``{"ready": true, "version": ...}``
(or ``{"ready": false, "error": ...}``). After that, ``{"evaluate": k}`` builds robot k
afresh, simulates it and answers with the CPU seconds that took (``time.process_time``)
and the core's speed; ``{"stop": true}`` ends the process.

The translation, in Revolve2's terms:

- core: ``Core`` with revolt's box and mass, its four slots at the box faces;
- brick: ``Brick`` with revolt's mass, placed with its centre where revolt puts it and its
  slots where revolt's are; Revolve2 puts a brick's centre half its length beyond the slot,
  so its box is given the length that makes that 19 mm (38 mm long instead of 41);
- active hinge: ``ActiveHinge`` with revolt's frame and servo boxes and masses, the servo's
  plate as Revolve2's second servo box (no mass, as in revolt), the axis and the child
  face at revolt's distances from the slot, revolt's +-45 degree range, effort and top
  speed. Revolve2 turns every hinge about the axis across its limb; revolt's vertical
  hinge (AJ2) is the same hinge rolled a quarter turn about the limb, and the module after
  it is rolled back, so revolt's other modules keep their orientation;
- brain: one oscillator per hinge with revolt's period, phase and amplitude, giving
  revolt's targets at every control step. Revolve2 drives the hinges with its own position
  servo (proportional and derivative gains of its V1 hinge, and its armature), not
  revolt's velocity servo;
- not translated: touch sensors (Revolve2 has none; revolt's are 3 g plates), the battery
  (unlimited on both sides), revolt's exploit checks and tilt samples.
"""

from __future__ import annotations

import json
import math
import sys
import time
from importlib import metadata
from typing import Any

import mujoco
import numpy as np
from pyrr import Vector3
from revolve2.modular_robot import ModularRobot, ModularRobotControlInterface
from revolve2.modular_robot.body.base import ActiveHinge, Body, Brick, Core
from revolve2.modular_robot.body.v1 import ActiveHingeV1
from revolve2.modular_robot.brain import Brain, BrainInstance
from revolve2.modular_robot.sensor_state import ModularRobotSensorState
from revolve2.modular_robot_simulation import ModularRobotScene, simulate_scenes
from revolve2.simulators.mujoco_simulator import LocalSimulator
from revolve2.simulators.mujoco_simulator._scene_to_model import scene_to_model
from revolve2.standards import terrains
from revolve2.standards.simulation_parameters import make_standard_batch_parameters

#: Where a translated anchor may lie from revolt's (m), and how far an axis may turn.
TOLERANCE = 1e-6
SLOT_INDEX = {
    "core": {"front": Core.FRONT, "left": Core.LEFT, "right": Core.RIGHT, "back": Core.BACK},
    "brick": {"front": Brick.FRONT, "left": Brick.LEFT, "right": Brick.RIGHT},
    "hinge": {"front": ActiveHinge.ATTACHMENT},
}


class Oscillators(Brain):
    """revolt's open-loop brain: hinge i follows oscillator i (period, phase, amplitude)."""

    def __init__(self, hinges: list[ActiveHinge], oscillators: list[list[float]], limit: float):
        self.hinges = hinges
        table = np.array(oscillators, dtype=np.float64).reshape(-1, 3)
        self.angular = 2.0 * math.pi / table[:, 0]
        self.offset = 2.0 * math.pi * table[:, 1]
        self.half = table[:, 2] / 2.0
        self.limit = limit

    def make_instance(self) -> BrainInstance:
        return _Running(self)


class _Running(BrainInstance):
    def __init__(self, brain: Oscillators) -> None:
        self.brain = brain
        self.time = 0.0

    def control(
        self,
        dt: float,
        sensor_state: ModularRobotSensorState,
        control_interface: ModularRobotControlInterface,
    ) -> None:
        self.time += dt
        b = self.brain
        # The output in [0, 1], then the hinge range: revolt's law for its targets.
        output = np.clip(0.5 + b.half * np.sin(b.angular * self.time - b.offset), 0.0, 1.0)
        for hinge, target in zip(b.hinges, (2.0 * output - 1.0) * b.limit, strict=True):
            control_interface.set_active_hinge_target(hinge, float(target))


def build(robot: dict[str, Any], geometry: dict[str, Any], friction: float) -> ModularRobot:
    """A Revolve2 robot with the body and brain revolt describes."""
    v1 = ActiveHingeV1(0.0)  # Revolve2's own servo: its gains and armature
    made: dict[int, Any] = {}
    rolled: dict[int, float] = {}
    kinds: dict[int, str] = {}
    hinge = _hinge(geometry["hinge"], v1, friction)
    for module in robot["modules"]:
        index, kind, parent = module["index"], module["kind"], module["parent"]
        roll = math.pi / 2 if kind == "hinge" and module["vertical"] else 0.0
        if parent is None:
            made[index] = Core(0.0, **_core(geometry["core"]), sensors=[])
        else:
            # A rotation is relative to the parent: undo the parent's roll, add our own.
            turn = roll - rolled[parent]
            if kind == "brick":
                made[index] = Brick(turn, **_brick(geometry["brick"]), sensors=[])
            else:
                made[index] = ActiveHinge(turn, **hinge, sensors=[])
            made[parent].set_child(made[index], SLOT_INDEX[kinds[parent]][module["slot"]])
        rolled[index], kinds[index] = roll, kind
    body = Body(made[0])
    hinges = [made[index] for index in robot["hinges"]]
    brain = Oscillators(hinges, robot["oscillators"], geometry["joint_limit"])
    return ModularRobot(body, brain)


def _core(g: dict[str, Any]) -> dict[str, Any]:
    return {"mass": g["mass"], "bounding_box": Vector3(g["size"]), "child_offset": g["reach"]}


def _brick(g: dict[str, Any]) -> dict[str, Any]:
    _, across, height = g["size"]
    box = Vector3([2.0 * g["centre"], across, height])
    return {"mass": g["mass"], "bounding_box": box, "child_offset": g["reach"]}


def _hinge(g: dict[str, Any], v1: ActiveHinge, friction: float) -> dict[str, Any]:
    frame_centre = g["frame_centre"]
    return {
        "frame_bounding_box": Vector3(g["frame_size"]),
        "servo1_bounding_box": Vector3(g["servo_size"]),
        "servo2_bounding_box": Vector3(g["plate_size"]),
        # Revolve2 measures the axis and the servo from the frame's centre.
        "frame_offset": 2.0 * frame_centre,
        "joint_offset": g["axis"] - frame_centre,
        "servo_offset": g["servo_centre"] - frame_centre,
        "child_offset": g["reach"] - g["servo_centre"],
        "frame_mass": g["frame_mass"],
        "servo1_mass": g["servo_mass"],
        "servo2_mass": 0.0,
        "static_friction": friction,
        "dynamic_friction": friction,
        "range": g["limit"],
        "effort": g["effort"],
        "velocity": g["velocity"],
        "armature": v1.armature,
        "pid_gain_p": v1.pid_gain_p,
        "pid_gain_d": v1.pid_gain_d,
    }


def _scene(robot: ModularRobot) -> ModularRobotScene:
    scene = ModularRobotScene(terrain=terrains.flat())
    scene.add_robot(robot)
    return scene


def check(robot: dict[str, Any], built: ModularRobot, timestep: float) -> str | None:
    """Why the compiled model's hinges are not where revolt's are, or None: every revolt
    hinge must have one MuJoCo hinge at the same point relative to the core (m) turning
    about the same axis."""
    scene, _ = _scene(built).to_simulation_scene()
    model, _ = scene_to_model(scene, timestep, cast_shadows=False, fast_sim=True)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    free = int(np.flatnonzero(model.jnt_type == mujoco.mjtJoint.mjJNT_FREE)[0])
    core = model.jnt_bodyid[free]
    # In the core's own frame: Revolve2 may set the whole robot down turned about z.
    turn = data.xmat[core].reshape(3, 3)
    hinges = np.flatnonzero(model.jnt_type == mujoco.mjtJoint.mjJNT_HINGE)
    anchors = (data.xanchor[hinges] - data.xpos[core]) @ turn
    axes = data.xaxis[hinges] @ turn
    if len(hinges) != len(robot["axes"]):
        return f"{len(hinges)} hinges built for {len(robot['axes'])}"
    for k, wanted in enumerate(robot["axes"]):
        near = np.linalg.norm(anchors - np.array(wanted["at"]), axis=1) < TOLERANCE
        same = np.linalg.norm(axes - np.array(wanted["axis"]), axis=1) < TOLERANCE
        if np.count_nonzero(near & same) != 1:
            return f"hinge {k} at {wanted['at']} about {wanted['axis']} has no counterpart"
    return None


def evaluate(robot: dict[str, Any], request: dict[str, Any]) -> tuple[float, float]:
    """CPU seconds of one evaluation (build, compile, simulate) and the core's speed."""
    s = request["settings"]
    started = time.process_time()
    built = build(robot, request["geometry"], s["friction"])
    parameters = make_standard_batch_parameters(
        simulation_time=s["duration"],
        sampling_frequency=s["sample_hz"],
        simulation_timestep=s["timestep"],
        control_frequency=s["control_hz"],
    )
    states = simulate_scenes(
        simulator=LocalSimulator(headless=True, num_simulators=1),
        batch_parameters=parameters,
        scenes=_scene(built),
    )
    spent = time.process_time() - started
    start, end = (states[k].get_modular_robot_simulation_state(built).get_pose() for k in (0, -1))
    moved = math.hypot(end.position.x - start.position.x, end.position.y - start.position.y)
    return spent, 100.0 * moved / s["duration"]


def main() -> None:
    request = json.loads(sys.stdin.readline())
    s = request["settings"]
    for k, robot in enumerate(request["robots"]):
        reason = check(robot, build(robot, request["geometry"], s["friction"]), s["timestep"])
        if reason is not None:
            print(json.dumps({"ready": False, "error": f"robot {k}: {reason}"}), flush=True)
            return
    version = metadata.version("revolve2-modular-robot-simulation")
    print(json.dumps({"ready": True, "version": version}), flush=True)
    for line in sys.stdin:
        message = json.loads(line)
        if message.get("stop"):
            return
        spent, speed = evaluate(request["robots"][message["evaluate"]], request)
        print(json.dumps({"cpu": spent, "speed": speed}), flush=True)


if __name__ == "__main__":
    main()
