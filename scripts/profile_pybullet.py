"""Where PyBullet's time goes on evolved robots: a sampling profile (py-spy, native
frames) of whole evaluations, split into collision detection, the constraint solver, the
articulated bodies' dynamics, the rest of PyBullet and Python.

A child process evaluates each chosen robot of the evolved set once (develop, URDF,
reset, load, simulate, measures: ``revolt.sim.simulate`` at the paper's protocol, 60 s)
while ``py-spy record --native`` samples its stacks; only samples inside those
evaluations count. py-spy comes from the bench's own environment (the peer part's, where
it is installed on first use), never from revolt's. Each sample goes to the innermost
frame that names a part:

- ``dynamics``: forward dynamics of the articulated bodies, their integration and
  kinematics (``solveExternalForces``, ``integrateTransforms``, ``predictUnconstraintMotion``);
- ``solver iterations`` / ``solver setup`` / ``solver, other``: the contacts, joint limits and
  motors as one constraint problem (``btMultiBodyConstraintSolver``): the sweeps
  (``numSolverIterations``), building the rows, and the islands around them;
- ``broadphase`` / ``narrowphase`` / ``collision, other``: bounding boxes and overlapping
  pairs, then contact points for each pair (``performDiscreteCollisionDetection``);
- ``step, other``: the rest of ``stepSimulation`` (islands, command processing, the
  notifications PyBullet's server makes for its client);
- ``PyBullet calls``: every other call into PyBullet (joint states, motor commands, poses,
  loading the URDF);
- ``python``: everything else (revolt's episode loop, the battery meter, the brain, numpy).

Shares of samples are shares of the process's time; the machine's load slows the whole
process alike, so they hold under load better than times do (the load is printed).

    .venv/bin/python scripts/profile_pybullet.py --robots 6
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path

import bench_evolved
import peer

from revolt.executors import EvalTask
from revolt.sim import simulate, warm_up

#: Innermost frame first: the first of these a frame's name contains decides the part.
PARTS = (
    ("solveExternalForces", "dynamics"),
    ("integrateTransforms", "dynamics"),
    ("integrateMultiBodyTransforms", "dynamics"),
    ("predictUnconstraintMotion", "dynamics"),
    ("forwardKinematics", "dynamics"),
    ("solveGroupCacheFriendlyIterations", "solver iterations"),
    ("solveGroupCacheFriendlySetup", "solver setup"),
    ("solveConstraints", "solver, other"),
    ("calculateOverlappingPairs", "broadphase"),
    ("updateAabbs", "broadphase"),
    ("dispatchAllCollisionPairs", "narrowphase"),
    ("performDiscreteCollisionDetection", "collision, other"),
    ("pybullet_stepSimulation", "step, other"),
    ("pybullet_", "PyBullet calls"),
)
ORDER = (
    "solver iterations", "solver setup", "solver, other", "broadphase", "narrowphase",
    "collision, other", "dynamics", "step, other", "PyBullet calls", "python",
)  # fmt: skip
GROUPS = {
    "solver": ("solver iterations", "solver setup", "solver, other"),
    "collision": ("broadphase", "narrowphase", "collision, other"),
}
MARK = "evaluate_one"


def evaluate_one(genotype: str, duration: float) -> float:
    """One evaluation, the frame the profile keeps; returns its simulated seconds."""
    task = EvalTask.of(bench_evolved.protocol(duration=duration), genotype)
    return simulate(task.job(task.develop())).lifetime


def evaluate(genotypes: Sequence[str], duration: float) -> None:
    """The child: every robot once, after the engines are open."""
    warm_up(("pybullet",))
    for genotype in genotypes:
        evaluate_one(genotype, duration)


def part_of(stack: list[str]) -> str:
    """The part of one sampled stack (outermost frame first)."""
    for frame in reversed(stack):
        for needle, part in PARTS:
            if needle in frame:
                return part
    return "python"


def shares(folded: Path) -> tuple[dict[str, float], int]:
    """Each part's share of the samples taken inside an evaluation, and their number."""
    counts: collections.Counter[str] = collections.Counter()
    for line in folded.read_text(encoding="utf-8").splitlines():
        stack, _, count = line.rpartition(" ")
        frames = [frame.split(" (")[0] for frame in stack.split(";")]
        if MARK in frames:
            counts[part_of(frames[frames.index(MARK) :])] += int(count)
    total = sum(counts.values())
    return {part: counts[part] / total for part in ORDER}, total


def py_spy(env: Path) -> Path:
    """py-spy in the bench's environment, installed there on first use."""
    python = peer.ensure_env(env, sys.stderr)
    if isinstance(python, str):
        raise SystemExit(f"profile: {python}")
    spy = python.parent / "py-spy"
    if not spy.is_file():
        subprocess.run([str(python), "-m", "pip", "install", "-q", "py-spy"], check=True)
    return spy


def chosen(path: Path, count: int) -> list[dict[str, str]]:
    """``count`` evolved robots of 8-9 joints, spread over the set (baseline, then battery)."""
    config = bench_evolved.protocol()
    rows = [
        row
        for row in bench_evolved.load_set(path)
        if row["source"] != "random"
        and 8 <= EvalTask.of(config, row["genotype"]).develop().body.joints <= 9
    ]
    step = max(1, len(rows) // count)
    return rows[::step][:count]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--robots", type=int, default=6, help="evolved robots of 8-9 joints")
    parser.add_argument("--duration", type=float, default=60.0, help="simulated s per robot")
    parser.add_argument("--rate", type=int, default=250, help="samples per second")
    parser.add_argument("--set", type=Path, default=bench_evolved.SET)
    parser.add_argument("--peer-env", type=Path, default=peer.default_env())
    parser.add_argument("--evaluate", nargs="*", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.evaluate is not None:
        evaluate(args.evaluate, args.duration)
        return
    rows = chosen(args.set, args.robots)
    load = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as folder:
        folded = Path(folder) / "stacks.txt"
        child = [sys.executable, __file__, "--duration", str(args.duration), "--evaluate"]
        command = [
            str(py_spy(args.peer_env)), "record", "--native", "--rate", str(args.rate),
            "--format", "raw", "--output", str(folded), "--",
            *child, *(row["genotype"] for row in rows),
        ]  # fmt: skip
        subprocess.run(command, check=True, capture_output=True)
        split, samples = shares(folded)
    groups = {name: sum(split[p] for p in parts) for name, parts in GROUPS.items()}
    print(
        f"profile  {len(rows)} robots x {args.duration:g} s, {samples} samples (load {load:.2f}): "
        + ", ".join(f"{part} {100 * share:.1f}%" for part, share in split.items()),
        file=sys.stderr,
    )
    result = {
        "robots": [row["robot_id"] for row in rows],
        "duration": args.duration,
        "samples": samples,
        "shares": {k: round(v, 4) for k, v in split.items()},
        "groups": {k: round(v, 4) for k, v in groups.items()},
        "load_avg": round(load, 2),
    }
    print(json.dumps(result))


if __name__ == "__main__":
    main()
