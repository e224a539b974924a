"""The plan `revolt evolve` prints before it starts, and the question it asks in a terminal."""

from __future__ import annotations

import os
import pty
import select
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

from revolt.cli import cli
from revolt.config import load_config
from revolt.plan import BENCH_CPU_S_PER_MINUTE, BENCH_REUSE, TERRAIN_COST, make_plan, stored_rates
from revolt.store import open_store

REPO = Path(__file__).resolve().parents[1]
EXPERIMENTS = REPO / "experiments.toml"


def test_the_paper_protocol_is_planned_as_a_long_run() -> None:
    configs = load_config(EXPERIMENTS, "paper")
    plan = make_plan(configs, {}, {})
    # 2 experiments x 10 repetitions x (mu + generations x lambda) evaluations.
    evolution = configs[0].evolution
    per_run = evolution.mu + evolution.generations * evolution.lam
    assert (len(configs), configs[0].repetitions, evolution.mu) == (2, 10, 100)
    assert plan.evaluations == 2 * 10 * per_run
    bench = BENCH_CPU_S_PER_MINUTE["pybullet"]
    expected = plan.evaluations * (1 - BENCH_REUSE["pybullet"]) * bench
    assert plan.cpu_s == pytest.approx(expected)
    assert plan.wall_s == pytest.approx(expected / configs[0].executor.workers)
    assert plan.needs_confirmation
    assert not make_plan(load_config(EXPERIMENTS, "quick"), {}, {}).needs_confirmation
    mujoco = make_plan(load_config(EXPERIMENTS, "paper-mujoco"), {}, {})
    assert mujoco.cpu_s < plan.cpu_s and {e.engine for e in mujoco.experiments} == {"mujoco"}


def test_rough_ground_is_priced_above_flat_ground() -> None:
    beyond = REPO / "beyond.toml"
    flat, rough = (
        make_plan(load_config(beyond, "paper", [name]), {}, {}).experiments[0]
        for name in ("battery", "battery-rough")
    )
    assert (flat.evaluations, flat.engine) == (rough.evaluations, rough.engine)
    assert rough.cpu_s_per_eval == pytest.approx(TERRAIN_COST["rough"] * flat.cpu_s_per_eval)
    assert rough.cpu_s > 2 * flat.cpu_s


def test_a_resumed_run_is_priced_from_its_stored_cpu_time(tiny_evolved_db: Path) -> None:
    configs = load_config(EXPERIMENTS, "tiny")
    with open_store(tiny_evolved_db, create=False) as store:
        costs = store.cost_frame()
        overview = store.runs_overview()
    rates = stored_rates(costs)
    simulated = costs[(costs["experiment"] == "battery") & ~costs["reused"]]
    assert rates["battery"][0] == pytest.approx(simulated["cpu_s"].mean())
    done = {(e.experiment, e.repetition): e.generation for e in overview}
    assert make_plan(configs, done, rates).evaluations == 0  # both runs are finished
    # One generation short of the end: lam evaluations left, at the stored rate.
    short = {key: 1 for key in done}
    plan = make_plan(configs, short, rates)
    lam = configs[0].evolution.lam
    assert [e.evaluations for e in plan.experiments] == [lam, lam]
    assert {e.source for e in plan.experiments} == {"database"}
    # Never started: the initial population and every generation, at the bench's rate.
    fresh = make_plan(configs, {}, {})
    mu, generations = configs[0].evolution.mu, configs[0].evolution.generations
    assert fresh.experiments[0].evaluations == mu + generations * lam
    assert fresh.experiments[0].source == "bench"


def test_resume_prints_the_plan_from_the_database(tiny_evolved_copy: Path) -> None:
    args = ["evolve", "--config", str(EXPERIMENTS), "--profile", "tiny", "--quiet"]
    result = CliRunner().invoke(cli, [*args, "--db", str(tiny_evolved_copy), "--resume"])
    assert result.exit_code == 0, result.output
    plan = result.output.split("Plan:\n", 1)[1].splitlines()
    assert plan[0].startswith("  baseline: 1 repetition x 2 generations, 0 evaluations")
    assert "(stored CPU time)" in plan[0]
    assert plan[2].startswith("  total: 0 evaluations")


def _paper_total() -> str:
    """The plan's total line of the paper's protocol, as evolve prints it."""
    return make_plan(load_config(EXPERIMENTS, "paper"), {}, {}).lines()[-1]


def _evolve_command(db: Path, *extra: str) -> list[str]:
    # No --profile: the default, the paper's whole protocol.
    evolve = [sys.executable, "-m", "revolt", "evolve", "--config", str(EXPERIMENTS)]
    return [*evolve, "--db", str(db), "--quiet", *extra]


def _read_until(fd: int, wanted: str, seconds: float) -> str:
    """What the pseudo-terminal shows until ``wanted`` appears (or the time is up)."""
    seen = b""
    deadline = time.monotonic() + seconds
    while wanted.encode() not in seen and time.monotonic() < deadline:
        ready, _, _ = select.select([fd], [], [], 0.2)
        if ready:
            try:
                seen += os.read(fd, 4096)
            except OSError:  # the child closed the terminal
                break
    return seen.decode(errors="replace")


@pytest.mark.slow
def test_a_terminal_is_asked_before_a_long_run_and_no_is_no(tmp_path: Path) -> None:
    db = tmp_path / "paper.db"
    controller, terminal = pty.openpty()
    command = _evolve_command(db)
    child = subprocess.Popen(command, stdin=terminal, stdout=terminal, stderr=terminal)
    os.close(terminal)
    try:
        shown = _read_until(controller, "Start it?", 60)
        assert _paper_total() in shown and "Start it? [y/N]" in shown, shown
        os.write(controller, b"n\n")
        shown += _read_until(controller, "not started", 30)
        assert child.wait(timeout=30) == 1
    finally:
        if child.poll() is None:
            child.kill()
        os.close(controller)
    assert "Error: not started: answer y, or add --yes" in shown
    assert "Traceback" not in shown
    assert not db.exists()  # nothing was created


@pytest.mark.slow
@pytest.mark.parametrize("where", ["a terminal with --yes", "no terminal"])
def test_a_long_run_starts_without_asking(tmp_path: Path, where: str) -> None:
    db = tmp_path / "paper.db"
    command = _evolve_command(db, "--workers", "1")
    if where == "no terminal":
        controller = None
        child = subprocess.Popen(
            command,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        assert child.stdout is not None
        shown = ""
        for line in child.stdout:
            shown += line
            if "evaluating the initial population" in line:
                break
    else:
        controller, terminal = pty.openpty()
        child = subprocess.Popen(
            [*command, "--yes"], stdin=terminal, stdout=terminal, stderr=terminal
        )
        os.close(terminal)
        shown = _read_until(controller, "evaluating the initial population", 60)
    try:
        # (One worker here: the same evaluations and CPU, twice the wall time.)
        assert _paper_total().split(" h CPU")[0] in shown, shown
        assert "evaluating the initial population" in shown and "Start it?" not in shown
        child.send_signal(signal.SIGTERM)
        assert child.wait(timeout=60) == 143
    finally:
        if child.poll() is None:
            child.kill()
        if controller is not None:
            os.close(controller)
