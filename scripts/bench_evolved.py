"""The evolved-population parts of ``make bench`` (see scripts/bench.py).

- ``evolved``: each robot of ``scripts/evolved.jsonl`` simulated at the protocol's
  settings (60 s) by revolt and by a bare PyBullet loop that sends the same servo
  commands and nothing else; CPU seconds, steps per second by size class, the overhead.
- ``schedule``: the share of worker time left idle by a generation of 100 of these robots
  on 2 workers, in the order they come and costliest first (list scheduling on their
  measured CPU costs, so the figure does not depend on the machine's load).
- ``settings``: for each PyBullet setting that costs time, the speed-up against the
  defaults (robot by robot, the settings in turn, twice, the lesser CPU of each) and how
  much it moves the outcomes (Spearman rank correlations of speed and energy, median
  relative change, robots whose measures stay the same bits); ``mujoco-settings`` does
  the same for MuJoCo's settings and options (scripts/bench_mujoco.py).
- ``engines`` (scripts/bench.py): the set on PyBullet and MuJoCo in one run, robot by robot.
- ``cost``: the share of robots the cache reused in a short ``repro``-like run (one
  repetition of both experiments, 5 s evaluations: reuse depends on the genotypes, not on
  the duration; or a finished database given with ``--reuse-db``) and what the paper's
  protocol (200,000 evaluations of 60 s) costs at the evolved set's CPU per evaluation;
  the same for MuJoCo in the ``engines`` part, from a short run on MuJoCo.

Timings are CPU seconds of this process (``time.process_time``), which a shared machine's
load hardly changes; the load average is printed beside them.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import time
from collections.abc import Callable, Sequence
from contextlib import AbstractContextManager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy import stats

from revolt.config import ExperimentConfig, load_config
from revolt.executors import EvalTask
from revolt.executors.task import expected_cost
from revolt.experiment import run_experiments
from revolt.sim import Job, Measures, SimSettings, simulate
from revolt.sim.bullet import pb
from revolt.sim.pybullet_engine import get_world
from revolt.store import open_store

REPO = Path(__file__).resolve().parents[1]
SET = REPO / "scripts" / "evolved.jsonl"
#: Evaluations in the paper's protocol: 2 experiments x 10 repetitions x (100 + 99 x 100),
#: the initial population and 99 bred generations.
PAPER_EVALUATIONS = 2 * 10 * (100 + 99 * 100)
SIZE_CLASSES = ((0, 3), (4, 7), (8, 10))
#: The settings study: name -> changes to the simulation settings.
VARIANTS: dict[str, dict[str, Any]] = {
    "solver_iterations 30": {"solver_iterations": 30},
    "solver_iterations 20": {"solver_iterations": 20},
    "solver_iterations 10": {"solver_iterations": 10},
    "cone_friction off": {"cone_friction": False},
    "contact_threshold 0.02": {"contact_threshold": 0.02},  # PyBullet's own default
    "contact_threshold 0.002": {"contact_threshold": 0.002},
}
#: MuJoCo's settings against its defaults (profile paper-mujoco).
MUJOCO_VARIANTS: dict[str, dict[str, Any]] = {
    # what revolt integrated with before the setting existed
    "mujoco_integrator implicitfast": {"mujoco_integrator": "implicitfast"},
    "mujoco_reference per-joint": {"mujoco_reference": "per-joint"},
    "both as before": {"mujoco_integrator": "implicitfast", "mujoco_reference": "per-joint"},
}


@dataclass(frozen=True)
class Timed:
    """One robot simulated by revolt and by the bare loop."""

    source: str
    joints: int
    steps: int
    revolt_cpu: float
    floor_cpu: float
    measures: Measures


def protocol(profile: str = "paper", duration: float | None = None) -> ExperimentConfig:
    """The paper's protocol as experiments.toml gives it (first experiment), at another
    simulated ``duration`` if one is given (a smoke run)."""
    config = load_config(REPO / "experiments.toml", profile)[0]
    if duration is None:
        return config
    return dataclasses.replace(
        config, simulation=dataclasses.replace(config.simulation, duration=duration)
    )


def load_set(path: Path = SET, count: int | None = None) -> list[dict[str, str]]:
    """The robots of the set (its first line says how it was made), the first ``count``
    of them if given."""
    lines = path.read_text(encoding="utf-8").splitlines()
    return [json.loads(line) for line in lines[1:] if line.strip()][:count]


def jobs(config: ExperimentConfig, rows: Sequence[dict[str, str]]) -> list[tuple[Job, float]]:
    """Each robot's job at the config's settings, with its expected cost."""
    out = []
    for row in rows:
        task = EvalTask.of(config, row["genotype"])
        robot = task.develop()
        out.append((task.job(robot), expected_cost(robot)))
    return out


def floor_cpu(
    job: Job, steps: int, exclude: Sequence[tuple[int, int]] = ()
) -> tuple[float, tuple[float, ...]]:
    """CPU seconds of the bare loop (setup excluded) and the core's final pose.

    It steps the same loaded robot with the same servo commands as revolt's episode, at
    the control steps, and nothing else: no battery, no balance, no checks. ``exclude``
    names pairs of rigid parts (by the joint each is the child of, -1 for the core's)
    that are kept from colliding (``setCollisionFilterPair``) before the first step.
    """
    settings = job.settings
    world = get_world()
    world.reset(settings)
    body = world.load(job.urdf, settings)
    joints = world.revolute_joints(body)
    c = world.client
    for a, b in exclude:
        link_a, link_b = (-1 if k < 0 else joints[k] for k in (a, b))
        pb.setCollisionFilterPair(body, body, link_a, link_b, 0, physicsClientId=c)
    limits = [pb.getJointInfo(body, j, physicsClientId=c)[10:12] for j in joints]
    every, dt = settings.control_every, settings.timestep
    started = time.process_time()
    for step in range(steps):
        if step % every == 0 and joints:
            _command(body, joints, limits, job.brain.targets(step * dt).tolist(), settings, c)
        pb.stepSimulation(physicsClientId=c)
    elapsed = time.process_time() - started
    position, orientation = pb.getBasePositionAndOrientation(body, physicsClientId=c)
    return elapsed, (*position, *orientation)


def _command(
    body: int,
    joints: list[int],
    limits: list[tuple[float, float]],
    targets: list[float],
    s: SimSettings,
    c: int,
) -> None:
    if s.servo == "velocity":
        angles = [state[0] for state in pb.getJointStates(body, joints, physicsClientId=c)]
        for joint, target, angle, (effort, _) in zip(joints, targets, angles, limits, strict=True):
            velocity = min(s.servo_speed, max(-s.servo_speed, s.servo_gain * (target - angle)))
            pb.setJointMotorControl2(
                body, joint, pb.VELOCITY_CONTROL, targetVelocity=velocity, force=effort,
                physicsClientId=c,
            )  # fmt: skip
        return
    for joint, target, (effort, velocity) in zip(joints, targets, limits, strict=True):
        pb.setJointMotorControl2(
            body, joint, pb.POSITION_CONTROL, targetPosition=target, force=effort,
            maxVelocity=velocity, physicsClientId=c,
        )  # fmt: skip


def time_set(config: ExperimentConfig, rows: Sequence[dict[str, str]]) -> list[Timed]:
    """Every robot of the set, by revolt and by the floor loop (which must agree)."""
    timed = []
    for row, (job, _) in zip(rows, jobs(config, rows), strict=True):
        started = time.process_time()
        measures = simulate(job)
        revolt_cpu = time.process_time() - started
        steps = round(measures.lifetime / job.settings.timestep)
        floor, pose = floor_cpu(job, steps)
        if measures.valid and pose != measures.final_pose:
            raise SystemExit(f"bench: the floor loop of {row['robot_id']} left revolt's path")
        joints = job.urdf.count('type="revolute"')
        timed.append(Timed(row["source"], joints, steps, revolt_cpu, floor, measures))
    return timed


def evolved_summary(timed: Sequence[Timed]) -> dict[str, Any]:
    """Steps per CPU second by size class and overall, CPU per evaluation, overhead."""
    by_class = {}
    for low, high in SIZE_CLASSES:
        mine = [t for t in timed if low <= t.joints <= high]
        if mine:
            steps = sum(t.steps for t in mine)
            by_class[f"{low}-{high}"] = {
                "robots": len(mine),
                "steps_per_s": round(steps / sum(t.revolt_cpu for t in mine)),
            }
    revolt_cpu = sum(t.revolt_cpu for t in timed)
    simulated = [t for t in timed if t.steps > 0]
    return {
        "robots": len(timed),
        "by_joints": by_class,
        "evolved_steps_per_s": round(sum(t.steps for t in timed) / revolt_cpu),
        "evolved_cpu_s_per_eval": round(revolt_cpu / len(timed), 4),
        "evolved_overhead_ratio": round(revolt_cpu / sum(t.floor_cpu for t in simulated), 3),
    }


def idle_share(costs: Sequence[float] | npt.NDArray[np.float64], workers: int = 2) -> float:
    """The share of worker time left idle when ``costs`` are handed out in this order.

    Each job goes to the first worker to come free (list scheduling); the generation
    lasts until its last job ends.
    """
    free = [0.0] * workers
    for cost in costs:
        k = int(np.argmin(free))
        free[k] += cost
    makespan = max(free)
    return 1.0 - sum(costs) / (workers * makespan) if makespan > 0 else 0.0


def schedule_summary(
    timed: Sequence[Timed], expected: Sequence[float], generation: int = 100, trials: int = 50
) -> dict[str, float]:
    """Mean idle share over ``trials`` generations drawn from the set, by dispatch order."""
    rng = np.random.default_rng(0)
    cpu = np.array([t.revolt_cpu for t in timed])
    guess = np.array(expected)
    shares: dict[str, list[float]] = {"as_born": [], "costliest_first": [], "oracle": []}
    for _ in range(trials):
        picked = rng.integers(len(timed), size=generation)
        shares["as_born"].append(idle_share(cpu[picked]))
        # Stable, as the pool's ledger: ties keep the order they were born in.
        by_guess = picked[np.argsort(-guess[picked], kind="stable")]
        shares["costliest_first"].append(idle_share(cpu[by_guess]))
        shares["oracle"].append(idle_share(np.sort(cpu[picked])[::-1]))
    return {f"idle_share_{k}": round(float(np.mean(v)), 4) for k, v in shares.items()}


def settings_study(
    config: ExperimentConfig,
    rows: Sequence[dict[str, str]],
    repeats: int = 2,
    variants: dict[str, dict[str, Any]] = VARIANTS,
) -> list[dict[str, Any]]:
    """For each variant: CPU speed-up and how far speed and energy move from the defaults.

    A variant is changes to the simulation settings; its key ``"within"``, if given, is a
    context (a function of no arguments returning a context manager) each of its
    evaluations runs inside, for what is not a setting (an option of a compiled model).
    Robot by robot, the defaults and every variant are simulated in turn, ``repeats``
    times with the order rotated, and each one's least CPU counts: load that comes and
    goes then falls on all settings alike instead of on whichever ran at the time.
    """
    runs: dict[str, tuple[ExperimentConfig, Callable[[], AbstractContextManager[Any]]]] = {
        "defaults": (config, contextlib.nullcontext)
    }
    for name, changes in variants.items():
        changes = dict(changes)
        within = changes.pop("within", contextlib.nullcontext)
        simulation = dataclasses.replace(config.simulation, **changes)
        runs[name] = (dataclasses.replace(config, simulation=simulation), within)
    names = list(runs)
    if rows:
        _timed(config, rows[0])  # the engine opened and warm: no first-time cost is timed
    cpu = {name: 0.0 for name in names}
    outcomes: dict[str, list[Measures]] = {name: [] for name in names}
    for index, row in enumerate(rows):
        best: dict[str, float] = {}
        for repeat in range(repeats):
            shift = (index + repeat) % len(names)
            for name in names[shift:] + names[:shift]:
                chosen, within = runs[name]
                with within():
                    spent, measures = _timed(chosen, row)
                best[name] = min(best.get(name, math.inf), spent)
                if repeat == 0:
                    outcomes[name].append(measures)
        for name in names:
            cpu[name] += best[name]
    base = (cpu["defaults"], outcomes["defaults"])
    return [{"setting": name, **_agreement(base, (cpu[name], outcomes[name]))} for name in variants]


def _timed(config: ExperimentConfig, row: dict[str, str]) -> tuple[float, Measures]:
    """CPU seconds of one evaluation (develop, URDF, simulation) and its measures."""
    started = time.process_time()
    ((job, _),) = jobs(config, [row])
    measures = simulate(job)
    return time.process_time() - started, measures


def _agreement(
    baseline: tuple[float, list[Measures]], variant: tuple[float, list[Measures]]
) -> dict[str, float]:
    """Speed-up, robots valid under both, Spearman and median relative change of speed and
    energy over those, and how many robots' measures are the defaults' bit for bit."""
    (base_cpu, base), (cpu, moved) = baseline, variant
    both = [(a, b) for a, b in zip(base, moved, strict=True) if a.valid and b.valid]
    out: dict[str, float] = {"speed_up": round(base_cpu / cpu, 3), "robots": float(len(both))}
    for measure in ("speed", "energy"):
        a = np.array([getattr(x, measure) for x, _ in both])
        b = np.array([getattr(y, measure) for _, y in both])
        rho = stats.spearmanr(a, b).statistic if len(both) > 1 else math.nan
        out[f"spearman_{measure}"] = round(float(rho), 4)
        scale = np.maximum(np.abs(a), 1e-12)
        change = np.median(np.abs(b - a) / scale) if both else math.nan
        out[f"median_change_{measure}"] = round(float(change), 4)
    same = sum(_bits(x) == _bits(y) for x, y in zip(base, moved, strict=True))
    out["identical"], out["robots_run"] = float(same), float(len(base))
    return out


def _bits(measures: Measures) -> str:
    return json.dumps(measures.to_dict())


def reuse_share(db: Path) -> float:
    """The share of a run's robots the cache reused (from its stored generation stats)."""
    with open_store(db, create=False) as store:
        overview = [o for o in store.runs_overview() if o.reused is not None]
    if not overview:
        return math.nan
    return float(np.mean([o.reused for o in overview]))


def short_run_reuse(
    folder: Path, workers: int = 2, profile: str = "repro", engine: str | None = None
) -> float:
    """Evolve a short ``profile``-like run into ``folder`` (on ``engine`` if given) and
    return its cache reuse."""
    simulation: dict[str, Any] = {"duration": 5.0}
    if engine is not None:
        simulation["engine"] = engine
    overrides = {"repetitions": 1, "simulation": simulation, "executor": {"workers": workers}}
    configs = load_config(REPO / "experiments.toml", profile, overrides=overrides)
    db = folder / "reuse.db"
    with open_store(db, create=True) as store:
        run_experiments(configs, store)
    return reuse_share(db)


def protocol_core_hours(cpu_s_per_eval: float, reused: float) -> float:
    """Core-hours of the paper's protocol at this cost, less the robots the cache reuses."""
    share = 0.0 if math.isnan(reused) else reused
    return PAPER_EVALUATIONS * cpu_s_per_eval * (1.0 - share) / 3600.0
