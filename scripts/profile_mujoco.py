"""Where MuJoCo's time goes on evolved robots: revolt's Python against the rollouts, and
within MuJoCo's step collision, building the constraints, the solver and the rest.

Each robot of the evolved set is evaluated at profile ``paper-mujoco`` (60 s, the
calibrated battery) by ``revolt.sim.simulate``, twice:

- **plain**: CPU seconds (``time.process_time``) of developing the genotype and writing
  the URDF, of compiling the model (``compile_robot``), of the ``mujoco.rollout`` calls
  that step each control period in C, and of the rest: revolt's Python around them (the
  commands, the checks, the meter, the samples, the measures);
- **timed**: the same with MuJoCo's own timers on (``mujoco.set_mjcb_time`` given
  libgomp's ``omp_get_wtime``, a C function, so no Python runs inside a step). Their
  durations split the step into kinematics, inertia (the mass matrix and its
  factorisation), collision (broadphase, narrowphase), building the constraint rows
  (``mj_makeConstraint`` and their projection), the solver (``mj_fwdConstraint``), the
  sensors and accelerations (the shared servo reference's torque sensors), integration
  and the rest. Each period's last step gives the contacts (against the ground and
  between the robot's own parts), the constraint rows and the solver's iterations. The
  timers cost little (the rollouts' wall time with them over without is printed); they
  give shares of the step, which the plain run's CPU seconds scale.

The two take turns robot by robot, and the timed run's measures must be the plain run's
bit for bit (the timers change nothing). Last, what the contacts cost per step: each robot
parked (its servos holding still) for ``--parked-steps`` steps from its start, with
contacts and without (gravity on: it falls freely), in turn.

    .venv/bin/python scripts/profile_mujoco.py            # the 57 robots, about 25 CPU s
"""

from __future__ import annotations

import argparse
import ctypes
import json
import os
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import bench_evolved
import mujoco
import numpy as np

from revolt.executors import EvalTask
from revolt.sim import Measures, mujoco_engine, simulate, warm_up

T = mujoco.mjtTimer
#: The step's parts: name -> (the timers it adds, the timers it takes away).
PHYSICS: dict[str, tuple[tuple[int, ...], tuple[int, ...]]] = {
    "kinematics": ((T.mjTIMER_POS_KINEMATICS,), ()),
    "inertia": ((T.mjTIMER_POS_INERTIA,), ()),
    "broadphase": ((T.mjTIMER_COL_BROAD,), ()),
    "narrowphase": ((T.mjTIMER_COL_NARROW,), ()),
    "collision, other": ((T.mjTIMER_POS_COLLISION,), (T.mjTIMER_COL_BROAD, T.mjTIMER_COL_NARROW)),
    "constraint rows": ((T.mjTIMER_POS_MAKE, T.mjTIMER_POS_PROJECT), ()),
    "position, other": (
        (T.mjTIMER_POSITION,),
        (
            T.mjTIMER_POS_KINEMATICS,
            T.mjTIMER_POS_INERTIA,
            T.mjTIMER_POS_COLLISION,
            T.mjTIMER_POS_MAKE,
            T.mjTIMER_POS_PROJECT,
        ),
    ),
    "velocity": ((T.mjTIMER_VELOCITY,), ()),
    "solver": ((T.mjTIMER_CONSTRAINT,), ()),
    "sensors, acceleration": (
        (T.mjTIMER_FORWARD,),
        (T.mjTIMER_POSITION, T.mjTIMER_VELOCITY, T.mjTIMER_ACTUATION, T.mjTIMER_CONSTRAINT),
    ),
    "integration": ((T.mjTIMER_ADVANCE,), ()),
    "step, other": ((T.mjTIMER_STEP,), (T.mjTIMER_FORWARD, T.mjTIMER_ADVANCE)),
}
GROUPS = {
    "collision": ("broadphase", "narrowphase", "collision, other"),
    "contacts' constraints (rows and solver)": ("constraint rows", "solver"),
}


@dataclass
class Tally:
    """What the instrumented runner saw: CPU and wall seconds in rollouts and compiling,
    timer durations, and per-period samples of the last step's contacts and rows."""

    timed: bool = False
    rollout_cpu: float = 0.0
    rollout_wall: float = 0.0
    compile_cpu: float = 0.0
    timers: np.ndarray = field(default_factory=lambda: np.zeros(T.mjNTIMER.value))
    samples: list[tuple[int, int, int, int]] = field(default_factory=list)


class Runner:
    """Stands in for the engine's rollout runner: times each call, reads the data after."""

    def __init__(self, inner: Any, tally: Tally) -> None:
        self.inner, self.tally = inner, tally

    def rollout(self, models: Sequence[Any], datas: Sequence[Any], *args: Any, **kw: Any) -> Any:
        data = datas[0]
        before = np.array([t.duration for t in data.timer]) if self.tally.timed else None
        cpu, wall = time.process_time(), time.perf_counter()
        result = self.inner.rollout(models, datas, *args, **kw)
        self.tally.rollout_cpu += time.process_time() - cpu
        self.tally.rollout_wall += time.perf_counter() - wall
        if before is not None:
            self.tally.timers += np.array([t.duration for t in data.timer]) - before
            self.tally.samples.append(_contacts(models[0], data))
        return result


def _contacts(model: Any, data: Any) -> tuple[int, int, int, int]:
    """Contacts with the ground, contacts between parts, constraint rows, solver iterations."""
    ground = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "ground")
    n = data.ncon
    pairs = np.stack([data.contact.geom1[:n], data.contact.geom2[:n]]) if n else np.zeros((2, 0))
    on_ground = int(np.count_nonzero((pairs == ground).any(axis=0)))
    return on_ground, n - on_ground, int(data.nefc), int(data.solver_niter[0])


def instrumented(tally: Tally) -> Callable[[], None]:
    """Put the counting runner and a timed ``compile_robot`` in the engine; the undo."""
    engine: Any = mujoco_engine
    inner, compile_robot = engine._rollout(), engine.compile_robot

    def timed_compile(*args: Any, **kw: Any) -> Any:
        started = time.process_time()
        try:
            return compile_robot(*args, **kw)
        finally:
            tally.compile_cpu += time.process_time() - started

    engine._roller, engine.compile_robot = Runner(inner, tally), timed_compile

    def undo() -> None:
        engine._roller, engine.compile_robot = inner, compile_robot

    return undo


def wall_clock() -> Any:
    """libgomp's ``omp_get_wtime``: seconds as a double from C, for MuJoCo's timers."""
    clock = ctypes.CDLL("libgomp.so.1").omp_get_wtime
    clock.restype = ctypes.c_double
    clock.argtypes = []
    return clock


def evaluate(task: EvalTask) -> tuple[float, float, Measures]:
    """One evaluation: CPU seconds in all, CPU seconds developing, the measures."""
    started = time.process_time()
    job = task.job(task.develop())
    developed = time.process_time()
    measures = simulate(job)
    return time.process_time() - started, developed - started, measures


def profile(
    tasks: Sequence[EvalTask], plain: Tally, timed: Tally
) -> tuple[float, float, list[Measures]]:
    """Each task plain, then timed (so load that comes and goes falls on both alike);
    the plain passes' CPU seconds in all and developing, and their measures."""
    total = develop = 0.0
    measures = []
    clock, previous = wall_clock(), mujoco.get_mjcb_time()
    for task in tasks:
        undo = instrumented(plain)
        try:
            spent, developing, outcome = evaluate(task)
        finally:
            undo()
        undo = instrumented(timed)
        mujoco.set_mjcb_time(clock)
        try:
            again = evaluate(task)[2]
        finally:
            mujoco.set_mjcb_time(previous)
            undo()
        if _bits([again]) != _bits([outcome]):
            raise SystemExit("profile: the timed run did not reproduce the plain run's measures")
        total, develop = total + spent, develop + developing
        measures.append(outcome)
    return total, develop, measures


def parked(tasks: Sequence[EvalTask], steps: int) -> dict[str, float]:
    """CPU us per step of each robot held still from its start, with and without contacts
    (the rollout alone, twice each in turn, the lesser counting)."""
    runner = mujoco_engine._rollout()
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS.value
    total = {"contacts": 0.0, "no contacts": 0.0}
    for task in tasks:
        job = task.job(task.develop())
        best = {name: float("inf") for name in total}
        for name in [*total, *reversed(total)]:
            robot = mujoco_engine.compile_robot(job.urdf, job.settings)  # type: ignore[attr-defined]
            model = robot.model
            if name == "no contacts":
                model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT.value
            data = mujoco.MjData(model)
            data.qpos[:] = robot.start
            state = np.empty(mujoco.mj_stateSize(model, spec))
            mujoco.mj_getState(model, data, state, spec)
            states = np.empty((1, steps, len(state)))
            controls = np.zeros((1, steps, model.nu))
            started = time.process_time()
            runner.rollout(
                [model], [data], state[None], controls, nstep=steps, state=states,
                skip_checks=True,
            )  # fmt: skip
            best[name] = min(best[name], time.process_time() - started)
        for name in total:
            total[name] += best[name]
    return {name: 1e6 * cpu / (steps * len(tasks)) for name, cpu in total.items()}


def _bits(measures: Sequence[Measures]) -> str:
    return json.dumps([m.to_dict() for m in measures])


def physics_shares(timers: np.ndarray) -> dict[str, float]:
    """Each part's share of the steps' time."""
    step = timers[T.mjTIMER_STEP.value]
    return {
        name: float(sum(timers[int(k)] for k in add) - sum(timers[int(k)] for k in take)) / step
        for name, (add, take) in PHYSICS.items()
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--set", type=Path, default=bench_evolved.SET)
    parser.add_argument("--robots", type=int, default=None, help="the set's first N robots")
    parser.add_argument("--duration", type=float, default=None, help="simulated s (default 60)")
    parser.add_argument("--profile", default="paper-mujoco", help="profile of experiments.toml")
    parser.add_argument("--parked-steps", type=int, default=3000, help="steps of each parked run")
    args = parser.parse_args()
    config = bench_evolved.protocol(args.profile, args.duration)
    rows = bench_evolved.load_set(args.set, args.robots)
    tasks = [EvalTask.of(config, row["genotype"]) for row in rows]
    load = os.getloadavg()[0]
    plain, timed = Tally(), Tally(timed=True)
    warm_up(("mujoco",))
    total, develop, measures = profile(tasks, plain, timed)
    still = parked(tasks, args.parked_steps)
    report(args, config, rows, load, total, develop, plain, timed, measures, still)


def report(
    args: argparse.Namespace,
    config: Any,
    rows: Sequence[dict[str, str]],
    load: float,
    total: float,
    develop: float,
    plain: Tally,
    timed: Tally,
    measures: Sequence[Measures],
    still: dict[str, float],
) -> None:
    steps = sum(round(m.lifetime / config.simulation.timestep) for m in measures)
    python = total - develop - plain.compile_cpu - plain.rollout_cpu
    evaluation = {
        "develop and URDF": develop,
        "compile the model": plain.compile_cpu,
        "rollouts (MuJoCo's steps)": plain.rollout_cpu,
        "revolt's Python in the episode": python,
    }
    physics = physics_shares(timed.timers)
    groups = {name: sum(physics[p] for p in parts) for name, parts in GROUPS.items()}
    samples = np.array(timed.samples, dtype=np.float64)
    counts = dict(zip(("ground_contacts", "self_contacts", "rows", "solver_iterations"),
                      samples.mean(axis=0).round(2).tolist(), strict=True))  # fmt: skip
    step_us = 1e6 * plain.rollout_cpu / steps
    for name, cpu in evaluation.items():
        print(f"evaluation  {name:32s} {100 * cpu / total:5.1f}%", file=sys.stderr)
    for name, share in physics.items():
        print(
            f"step        {name:32s} {100 * share:5.1f}%  {share * step_us:5.2f} us",
            file=sys.stderr,
        )
    print(
        f"profile     {len(rows)} robots, {total / len(rows):.4f} CPU s per evaluation, "
        f"{step_us:.1f} CPU us per step in rollouts; per step: "
        + ", ".join(f"{k} {v:g}" for k, v in counts.items())
        + f"; rollouts' wall time with the timers {timed.rollout_wall / plain.rollout_wall:.3f}"
        f" of without (load average {load:.2f})",
        file=sys.stderr,
    )
    print(
        f"parked      CPU us per step with contacts {still['contacts']:.2f}, without "
        f"{still['no contacts']:.2f}: the contacts are "
        f"{100 * (1 - still['no contacts'] / still['contacts']):.0f}% of a step",
        file=sys.stderr,
    )
    result = {
        "robots": len(rows),
        "profile": args.profile,
        "duration": config.simulation.duration,
        "cpu_s_per_eval": round(total / len(rows), 4),
        "evaluation_shares": {k: round(v / total, 4) for k, v in evaluation.items()},
        "step_shares": {k: round(v, 4) for k, v in physics.items()},
        "step_groups": {k: round(v, 4) for k, v in groups.items()},
        "rollout_us_per_step": round(step_us, 2),
        "per_step": counts,
        "timer_overhead": round(timed.rollout_wall / plain.rollout_wall, 3),
        "parked_us_per_step": {k: round(v, 2) for k, v in still.items()},
        "load_avg": round(load, 2),
    }
    print(json.dumps(result))


if __name__ == "__main__":
    main()
