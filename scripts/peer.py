"""The standing peer comparison: revolt's evolved bodies in Revolve2 1.2.4, timed beside
revolt on MuJoCo and on PyBullet (``scripts/bench.py --parts peer``).

Revolve2 is never a dependency of revolt. It lives in a virtual environment of its own,
made on first use under ``~/.cache/revolt-bench/revolve2`` (``--peer-env``; the packages
``revolve2-modular-robot-simulation``, ``revolve2-mujoco-simulator`` and
``revolve2-standards`` at 1.2.4 from PyPI), and ``scripts/peer_revolve2.py`` runs inside
it. This side develops every robot of the evolved set with revolt and hands the other
side a plain description of it (:func:`describe`: the module tree, each hinge's
orientation, the oscillators, the module geometry), so the two never share an import.

Each robot is evaluated by revolt on PyBullet, by revolt on MuJoCo and by Revolve2 at the
same step, control rate and duration with an unlimited battery (revolt's capacity at its
largest, 1e6 J), the three taking turns robot by robot ``--repeats`` times, the order
rotated, the least CPU time of each counting. CPU time is ``time.process_time`` inside
the process that simulates: this one for revolt, the Revolve2 process for Revolve2, and
an evaluation is everything from the genotype (revolt) or the body description
(Revolve2) to the end of the run: building the model, loading it, simulating.

What the translation keeps and what it cannot is in docs/PERFORMANCE.md ("Peer
comparison"); the Revolve2 side checks every built robot's hinge axes and anchors
against the ones revolt's layout gives before anything is timed.
"""

from __future__ import annotations

import dataclasses
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
import venv
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

from revolt.body import robogen
from revolt.body.develop import Robot
from revolt.body.modules import (
    BRICK_MASS,
    BRICK_SIZE,
    CORE_MASS,
    CORE_SIZE,
    FRAME_MASS,
    FRAME_SIZE,
    HINGE,
    HINGE_EFFORT,
    HINGE_LIMIT,
    HINGE_VELOCITY,
    PLATE_SIZE,
    SENSOR,
    SERVO_MASS,
    SERVO_SIZE,
)
from revolt.brain import JOINT_LIMIT
from revolt.config import ExperimentConfig
from revolt.executors import EvalTask
from revolt.sim import Measures, simulate, warm_up
from revolt.sim.engine import refused

REPO = Path(__file__).resolve().parents[1]
PEER_SCRIPT = REPO / "scripts" / "peer_revolve2.py"
PEER_VERSION = "1.2.4"
PEER_PACKAGES = tuple(
    f"{name}=={PEER_VERSION}"
    for name in (
        "revolve2-modular-robot-simulation",
        "revolve2-mujoco-simulator",
        "revolve2-standards",
    )
)
#: revolt's largest battery: no evaluation of 60 s comes near it.
UNLIMITED = 1e6
#: Labels of the three evaluators, in the order of the first turn.
EVALUATORS = ("pybullet", "mujoco", "revolve2")


def default_env() -> Path:
    """Where the Revolve2 environment is made unless ``--peer-env`` says otherwise."""
    return Path.home() / ".cache" / "revolt-bench" / "revolve2"


def geometry() -> dict[str, Any]:
    """The module sizes (m), masses (kg) and offsets of revolt's RoboGen layout: what the
    other side needs to build the same boxes in the same places."""
    return {
        "core": {"size": CORE_SIZE, "mass": CORE_MASS, "reach": robogen.CORE_REACH},
        "brick": {
            "size": BRICK_SIZE,
            "mass": BRICK_MASS,
            "centre": robogen.BRICK_CENTRE,
            "reach": robogen.BRICK_REACH,
        },
        "hinge": {
            "frame_size": FRAME_SIZE,
            "frame_mass": FRAME_MASS,
            "frame_centre": robogen.FRAME_CENTRE,
            "axis": robogen.HINGE_AXIS,
            "servo_size": SERVO_SIZE,
            "servo_mass": SERVO_MASS,
            "servo_centre": robogen.SERVO_CENTRE,
            "plate_size": PLATE_SIZE,
            "reach": robogen.HINGE_REACH,
            "limit": HINGE_LIMIT,
            "effort": HINGE_EFFORT,
            "velocity": HINGE_VELOCITY,
        },
        "joint_limit": JOINT_LIMIT,
    }


def describe(robot: Robot) -> dict[str, Any]:
    """A developed robot as plain data: its modules (sensors left out: Revolve2 has no
    touch sensor), its oscillators in joint order, and where revolt's layout puts each
    hinge's axis (its point relative to the core's centre, and its direction)."""
    if robot.body.layout != "robogen":
        raise ValueError(f"the {robot.body.layout!r} layout has no Revolve2 counterpart")
    fields = ("index", "kind", "parent", "slot", "vertical")
    modules = [
        {name: getattr(m, name) for name in fields} for m in robot.body.modules if m.kind != SENSOR
    ]
    axes = [
        {"at": link.frame, "axis": link.axis}
        for link in robogen.links(robot.body)
        if link.joint is not None
    ]
    hinges = [m["index"] for m in modules if m["kind"] == HINGE]
    oscillators = [(o.period, o.phase, o.amplitude) for o in robot.brain.oscillators]
    if len(axes) != len(hinges) or len(oscillators) != len(hinges):
        raise ValueError("a body's hinges, joints and oscillators must agree in number")
    return {"modules": modules, "hinges": hinges, "oscillators": oscillators, "axes": axes}


def ensure_env(env: Path, log: IO[str]) -> Path | str:
    """The Revolve2 environment's Python, made on first use, or why it cannot be made."""
    python = env / "bin" / "python"
    stamp = env / f".revolt-peer-{PEER_VERSION}"
    if stamp.is_file() and python.is_file():
        return python
    print(f"peer     making the Revolve2 {PEER_VERSION} environment in {env}", file=log)
    try:
        venv.EnvBuilder(with_pip=True, clear=True).create(env)
    except (OSError, subprocess.CalledProcessError) as exc:
        return f"cannot make a virtual environment at {env}: {exc}"
    done = subprocess.run(
        [str(python), "-m", "pip", "install", "-q", "--disable-pip-version-check", *PEER_PACKAGES],
        capture_output=True,
        text=True,
    )
    if done.returncode != 0:
        last = (done.stderr.strip().splitlines() or ["pip failed"])[-1]
        return f"pip could not install Revolve2 {PEER_VERSION} into {env} ({last})"
    stamp.write_text(" ".join(PEER_PACKAGES) + "\n", encoding="utf-8")
    return python


class Peer:
    """The Revolve2 process: it builds every robot once (checking the translation), then
    evaluates robot ``k`` whenever asked and answers with its CPU seconds."""

    def __init__(self, python: Path, request: dict[str, Any]) -> None:
        # Its stderr (Revolve2 warns of a missing display) is shown only if it fails.
        self._errors = tempfile.TemporaryFile("w+", encoding="utf-8")  # noqa: SIM115
        self._process = subprocess.Popen(
            [str(python), str(PEER_SCRIPT)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=self._errors,
            text=True,
            env={**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")},
        )
        self._send(request)
        ready = self._receive()
        if not ready.get("ready"):
            raise SystemExit(f"peer: the Revolve2 side refused the bodies: {ready.get('error')}")
        self.version = str(ready["version"])

    def _send(self, message: object) -> None:
        assert self._process.stdin is not None
        self._process.stdin.write(json.dumps(message) + "\n")
        self._process.stdin.flush()

    def _receive(self) -> dict[str, Any]:
        assert self._process.stdout is not None
        line = self._process.stdout.readline()
        if not line:
            code = self._process.wait()
            self._errors.seek(0)
            last = (self._errors.read().strip().splitlines() or [""])[-1]
            raise SystemExit(f"peer: the Revolve2 side ended (exit {code}): {last}")
        answer: dict[str, Any] = json.loads(line)
        return answer

    def evaluate(self, index: int) -> tuple[float, float]:
        """CPU seconds of one evaluation of robot ``index`` and the core's speed (cm/s)."""
        self._send({"evaluate": index})
        answer = self._receive()
        return float(answer["cpu"]), float(answer["speed"])

    def close(self) -> None:
        self._send({"stop": True})
        self._process.wait(timeout=30)
        self._errors.close()


@dataclass(frozen=True)
class Timing:
    """One robot: least CPU seconds per evaluator, and each one's speed (cm/s)."""

    robot_id: str
    joints: int
    cpu: dict[str, float]
    speed: dict[str, float]


def protocol_at(config: ExperimentConfig, duration: float) -> ExperimentConfig:
    """The config at ``duration`` with an unlimited battery."""
    simulation = dataclasses.replace(config.simulation, duration=duration, capacity=UNLIMITED)
    return dataclasses.replace(config, simulation=simulation)


def _revolt(config: ExperimentConfig, genotype: str) -> tuple[float, Measures]:
    started = time.process_time()
    task = EvalTask.of(config, genotype)
    measures = simulate(task.job(task.develop()))
    return time.process_time() - started, measures


def time_robots(
    configs: dict[str, ExperimentConfig],
    rows: Sequence[dict[str, str]],
    peer: Peer,
    repeats: int,
) -> list[Timing]:
    """Every robot on the three evaluators in turn, ``repeats`` times, the order rotated."""
    out = []
    for index, row in enumerate(rows):
        cpu = {name: float("inf") for name in EVALUATORS}
        speed: dict[str, float] = {}
        for turn in range(repeats):
            shift = (index + turn) % len(EVALUATORS)
            for name in EVALUATORS[shift:] + EVALUATORS[:shift]:
                if name == "revolve2":
                    spent, speed[name] = peer.evaluate(index)
                else:
                    spent, measures = _revolt(configs[name], row["genotype"])
                    speed[name] = measures.speed
                cpu[name] = min(cpu[name], spent)
        joints = len(EvalTask.of(configs["pybullet"], row["genotype"]).develop().body.hinges)
        out.append(Timing(row["robot_id"], joints, cpu, speed))
    return out


def simulable(config: ExperimentConfig, rows: Sequence[dict[str, str]]) -> list[dict[str, str]]:
    """The evolved robots revolt simulates (not random, not refused at birth)."""
    kept = []
    for row in rows:
        job = EvalTask.of(config, row["genotype"]).job(_robot(config, row))
        if row["source"] != "random" and refused(job) is None:
            kept.append(row)
    return kept


def _robot(config: ExperimentConfig, row: dict[str, str]) -> Robot:
    return EvalTask.of(config, row["genotype"]).develop()


def request(config: ExperimentConfig, rows: Sequence[dict[str, str]]) -> dict[str, Any]:
    """What the Revolve2 side is sent: the settings, the geometry and every body."""
    s = config.simulation
    return {
        "settings": {
            "duration": s.duration,
            "timestep": s.timestep,
            "control_hz": s.control_hz,
            "sample_hz": s.sample_hz,
            "friction": s.friction,
        },
        "geometry": geometry(),
        "robots": [describe(_robot(config, row)) for row in rows],
    }


def summarise(timings: Sequence[Timing]) -> dict[str, Any]:
    """CPU seconds per evaluation of each evaluator, and Revolve2's over revolt's (how
    many times Revolve2's CPU per evaluation revolt's throughput is), by size class."""
    classes = {"all": (0, 100), "8-10": (8, 10), "4-7": (4, 7), "0-3": (0, 3)}
    out: dict[str, Any] = {}
    for label, (low, high) in classes.items():
        mine = [t for t in timings if low <= t.joints <= high]
        if not mine:
            continue
        cpu = {name: sum(t.cpu[name] for t in mine) / len(mine) for name in EVALUATORS}
        out[label] = {
            "robots": len(mine),
            "cpu_s_per_eval": {name: round(v, 4) for name, v in cpu.items()},
            "mujoco_vs_revolve2": round(cpu["revolve2"] / cpu["mujoco"], 2),
            "pybullet_vs_revolve2": round(cpu["revolve2"] / cpu["pybullet"], 2),
            "median_speed_cm_s": {
                name: round(statistics.median(t.speed[name] for t in mine), 3)
                for name in EVALUATORS
            },
        }
    return out


def run(
    config_path: Path,
    rows: Sequence[dict[str, str]],
    duration: float,
    repeats: int,
    env: Path,
    log: IO[str] = sys.stderr,
) -> dict[str, Any]:
    """The whole comparison; ``{"peer_skipped": reason}`` when Revolve2 cannot be had."""
    from revolt.config import load_config

    python = ensure_env(env, log)
    if isinstance(python, str):
        print(f"peer     skipped: {python}", file=log)
        return {"peer_skipped": python}
    configs = {
        "pybullet": protocol_at(load_config(config_path, "paper")[0], duration),
        "mujoco": protocol_at(load_config(config_path, "paper-mujoco")[0], duration),
    }
    kept = simulable(configs["pybullet"], rows)
    warm_up(("pybullet", "mujoco"))
    peer = Peer(python, request(configs["pybullet"], kept))
    try:
        load_before = os.getloadavg()[0]
        timings = time_robots(configs, kept, peer, repeats)
        load_after = os.getloadavg()[0]
    finally:
        peer.close()
    return {
        "peer_version": peer.version,
        "peer_duration": duration,
        "peer_repeats": repeats,
        "peer": summarise(timings),
        "peer_load": [round(load_before, 2), round(load_after, 2)],
        "peer_robots": [dataclasses.asdict(t) for t in timings],
    }
