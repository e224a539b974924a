"""MuJoCo's parts of ``make bench`` (see scripts/bench.py).

- ``mujoco-settings``: the study of scripts/bench_evolved.py against profile
  ``paper-mujoco``: revolt's MuJoCo settings (its integrator, its servos' reference), and
  MuJoCo's own options that revolt leaves at their defaults, set on each compiled model
  (the solver, its iterations and tolerances, the friction cone, the Jacobian, contact
  dimensions and margins, the midphase, warm starts), the bound of what dropping
  self-collision (so any exclusion of pairs) would save, and the episode's block of
  periods (revolt's Python between rollouts, which changes no outcome). What the contacts
  themselves cost per step is in scripts/profile_mujoco.py: with contacts off a robot
  falls through the ground and its run ends at the speed check, so an evaluation's CPU
  says nothing about a step's.
- the MuJoCo protocol's cost, after the ``engines`` part: the share of robots the cache
  reused in a short run on MuJoCo (or a finished MuJoCo database) and the paper's
  protocol at the evolved set's MuJoCo CPU per evaluation.
"""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import bench_evolved
import mujoco

from revolt.sim import mujoco_engine

Tweak = Callable[[mujoco.MjModel], None]


@contextlib.contextmanager
def _patched(name: str, value: Any) -> Iterator[None]:
    """``revolt.sim.mujoco_engine.NAME`` set to ``value`` for the duration."""
    engine: Any = mujoco_engine
    before = getattr(engine, name)
    setattr(engine, name, value)
    try:
        yield
    finally:
        setattr(engine, name, before)


def model_option(tweak: Tweak) -> Callable[[], contextlib.AbstractContextManager[None]]:
    """A study's context: every model the engine compiles is changed by ``tweak`` first."""
    compile_robot = mujoco_engine.compile_robot  # type: ignore[attr-defined]  # the name the engine calls

    def tweaked(*args: Any, **kw: Any) -> Any:
        robot = compile_robot(*args, **kw)
        tweak(robot.model)
        return robot

    return lambda: _patched("compile_robot", tweaked)


@contextlib.contextmanager
def _blocks(count: int) -> Iterator[None]:
    with _patched("PERIODS_PER_BLOCK", count), _patched("PERIODS_PER_LONG_BLOCK", count):
        yield


def periods_per_block(count: int) -> Callable[[], contextlib.AbstractContextManager[None]]:
    """A study's context: the episode simulates ``count`` control periods in every block."""
    return lambda: _blocks(count)


def _option(**values: Any) -> Tweak:
    def tweak(model: mujoco.MjModel) -> None:
        for key, value in values.items():
            setattr(model.opt, key, value)

    return tweak


def _disable(flag: str) -> Tweak:
    def tweak(model: mujoco.MjModel) -> None:
        model.opt.disableflags |= getattr(mujoco.mjtDisableBit, flag).value

    return tweak


def _geoms(**values: Any) -> Tweak:
    """Set ``geom_KEY`` of every geom (the ground's too: a contact takes the larger)."""

    def tweak(model: mujoco.MjModel) -> None:
        for key, value in values.items():
            getattr(model, f"geom_{key}")[:] = value

    return tweak


def _elliptic_impratio(model: mujoco.MjModel) -> None:
    model.opt.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    model.opt.impratio = 10.0


_SOLVER, _CONE, _JACOBIAN = mujoco.mjtSolver, mujoco.mjtCone, mujoco.mjtJacobian
#: MuJoCo's options (name -> a tweak of the compiled model); MuJoCo's defaults otherwise:
#: Newton, 100 iterations, tolerance 1e-8, 50 line-search iterations, pyramidal cones,
#: the Jacobian dense or sparse by size, condim 3, no margin, midphase and warm start on.
OPTIONS: dict[str, Tweak] = {
    "iterations 10 (default 100)": _option(iterations=10),
    "iterations 3": _option(iterations=3),
    "tolerance 1e-6 (default 1e-8)": _option(tolerance=1e-6),
    "ls_iterations 10 (default 50)": _option(ls_iterations=10),
    "solver CG (default Newton)": _option(solver=_SOLVER.mjSOL_CG),
    "solver PGS": _option(solver=_SOLVER.mjSOL_PGS),
    "cone elliptic (default pyramidal)": _option(cone=_CONE.mjCONE_ELLIPTIC),
    "cone elliptic, impratio 10": _elliptic_impratio,
    "jacobian sparse (default auto)": _option(jacobian=_JACOBIAN.mjJAC_SPARSE),
    "jacobian dense": _option(jacobian=_JACOBIAN.mjJAC_DENSE),
    "condim 1 (default 3)": _geoms(condim=1),
    "margin 1 mm (default 0)": _geoms(margin=0.001),
    "midphase off": _disable("mjDSBL_MIDPHASE"),
    "warm start off": _disable("mjDSBL_WARMSTART"),
}


def variants() -> dict[str, dict[str, Any]]:
    """Every variant of the MuJoCo study, in the settings study's form."""
    out: dict[str, dict[str, Any]] = {
        # what revolt integrated with before the settings existed
        "mujoco_integrator implicitfast": {"mujoco_integrator": "implicitfast"},
        "mujoco_reference per-joint": {"mujoco_reference": "per-joint"},
        "both as before": {"mujoco_integrator": "implicitfast", "mujoco_reference": "per-joint"},
        # what excluding pairs that can never touch could save at most
        "self_collision off (a bound)": {"self_collision": False},
    }
    out.update({name: {"within": model_option(tweak)} for name, tweak in OPTIONS.items()})
    for count in (8, 16):  # the default: 8, and 32 while the battery is far from dry
        out[f"{count} periods in every block"] = {"within": periods_per_block(count)}
    out["the defaults again (the noise)"] = {}  # what a speed-up of nothing reads as
    return out


def protocol_cost(
    cpu_s_per_eval: float, reuse_db: Path | None, profile: str, caveat: str = ""
) -> dict[str, Any]:
    """The paper's protocol on MuJoCo: the evolved set's CPU per evaluation, less the share
    the cache reused in a short ``profile``-like run on MuJoCo (or in ``reuse_db``);
    ``caveat`` says when the evaluations were shorter than the protocol's."""
    if reuse_db is not None:
        reused = bench_evolved.reuse_share(reuse_db)
    else:
        with tempfile.TemporaryDirectory() as folder:
            reused = bench_evolved.short_run_reuse(Path(folder), profile=profile, engine="mujoco")
    hours = bench_evolved.protocol_core_hours(cpu_s_per_eval, reused)
    print(
        f"cost     MuJoCo: cache reuse {reused:.3f}; the paper's protocol "
        f"({bench_evolved.PAPER_EVALUATIONS} evaluations) {hours:.2f} core-hours{caveat} "
        f"(load average {os.getloadavg()[0]:.2f})",
        file=sys.stderr,
    )
    return {
        "cache_reuse_share_mujoco": None if reused != reused else round(reused, 4),
        "paper_protocol_core_hours_mujoco": round(hours, 2),
    }
