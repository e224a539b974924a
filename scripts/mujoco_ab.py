"""Two revolt trees' MuJoCo episodes in one process: CPU seconds and the same bits.

The tree to compare with (``--base``: a checkout of another commit, e.g. made by
``git archive COMMIT | tar -x -C /tmp/base``) is imported first, its modules then moved
out of the way, and this tree's imported after; both build their jobs of the evolved set
(``scripts/evolved.jsonl``) at profile ``paper-mujoco`` with their own code, and
``simulate_mujoco`` of each runs robot by robot in turns (the order alternating, so load
that comes and goes falls on both alike). Every pair of measures must be equal (the
dicts' reprs, so every float to the bit); the CPU seconds (``time.process_time``) of each
tree's episodes are summed. Developing and compiling are outside the timings.

    .venv/bin/python scripts/mujoco_ab.py --base /tmp/base --robots 12 --rounds 4
    .venv/bin/python scripts/mujoco_ab.py --base /tmp/base --capacity 3.05   # the protocol
    .venv/bin/python scripts/mujoco_ab.py --base /tmp/base --sim power=original --rounds 1
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parents[1]


def load(root: Path, args: argparse.Namespace) -> tuple[Any, list[Any]]:
    """The tree's ``simulate_mujoco`` and its jobs; its modules leave ``sys.modules``."""
    paths = [str(root), str(root / "scripts")]
    sys.path[:0] = paths
    try:
        import bench_evolved

        from revolt.executors import EvalTask
        from revolt.sim import mujoco_engine, warm_up

        warm_up(("mujoco",))
        config = bench_evolved.protocol("paper-mujoco", args.duration)
        changes = {"capacity": args.capacity, **dict(_setting(text) for text in args.sim)}
        settings = dataclasses.replace(config.simulation, **changes)
        config = dataclasses.replace(config, simulation=settings)
        rows = bench_evolved.load_set(count=args.robots)[:: args.every]
        tasks = [EvalTask.of(config, row["genotype"]) for row in rows]
        jobs = [task.job(task.develop()) for task in tasks]
    finally:
        del sys.path[: len(paths)]
    if not Path(mujoco_engine.__file__).resolve().is_relative_to(root):
        raise SystemExit(f"{root}: its revolt was not the one imported ({mujoco_engine.__file__})")
    for name in [n for n in sys.modules if n == "revolt" or n.startswith("revolt.")]:
        del sys.modules[name]
    del sys.modules["bench_evolved"]
    return mujoco_engine.simulate_mujoco, jobs


def _setting(text: str) -> tuple[str, Any]:
    """``KEY=VALUE`` as a simulation setting: the value as JSON if it reads as JSON."""
    key, _, value = text.partition("=")
    try:
        return key, json.loads(value)
    except json.JSONDecodeError:
        return key, value


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--base", type=Path, required=True, help="the other revolt tree")
    parser.add_argument("--robots", type=int, default=None, help="the set's first N robots")
    parser.add_argument("--every", type=int, default=1, help="every k-th of them")
    parser.add_argument("--rounds", type=int, default=2, help="turns per robot and tree")
    parser.add_argument("--duration", type=float, default=60.0, help="simulated s")
    parser.add_argument("--capacity", type=float, default=1e6, help="battery (J)")
    parser.add_argument(
        "--sim", action="append", default=[], metavar="KEY=VALUE", help="a simulation setting"
    )
    args = parser.parse_args()
    sides = {"base": load(args.base.resolve(), args), "this": load(HERE, args)}
    cpu = dict.fromkeys(sides, 0.0)
    load_before = os.getloadavg()
    robots = len(sides["this"][1])
    for turn in range(args.rounds):
        for index in range(robots):
            order = ["base", "this"] if (index + turn) % 2 == 0 else ["this", "base"]
            seen = {}
            for name in order:
                simulate, jobs = sides[name]
                started = time.process_time()
                measures = simulate(jobs[index])
                cpu[name] += time.process_time() - started
                seen[name] = repr(measures.to_dict())
            if seen["base"] != seen["this"]:
                raise SystemExit(f"robot {index}: the trees' measures differ: {seen}")
    evaluations = robots * args.rounds
    result = {
        "robots": robots,
        "rounds": args.rounds,
        "duration": args.duration,
        "capacity": args.capacity,
        "settings": dict(_setting(text) for text in args.sim),
        "cpu_s_per_eval": {k: round(v / evaluations, 4) for k, v in cpu.items()},
        "this_over_base": round(cpu["this"] / cpu["base"], 4),
        "identical": True,
        "load_avg": [round(load_before[0], 2), round(os.getloadavg()[0], 2)],
    }
    print(json.dumps(result))


if __name__ == "__main__":
    main()
