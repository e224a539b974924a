"""The same batch on the process pool and on Ray, 1 and 2 workers (best of 3 batches).

20 seeded random robots of the ``quick`` profile (15 simulated s each). Each executor
first runs the batch once, so every worker is started and has PyBullet loaded. Run from
the repository root: ``.venv/bin/python scripts/scaling.py`` (about 2 minutes; a file,
because the pool's spawned workers import the main module again).
"""

from __future__ import annotations

import time

import numpy as np

from revolt.config import load_config
from revolt.executors import EvalTask, ExecutorSettings, open_executor
from revolt.genotype import random_genotype, to_json


def main() -> None:
    config = load_config("experiments.toml", "quick", ["battery"])[0]
    rng = np.random.default_rng(0)
    tasks = [EvalTask.of(config, to_json(random_genotype(rng, config.genotype))) for _ in range(20)]
    jobs = [task.job(task.develop()) for task in tasks]
    for kind in ("pool", "ray"):
        for workers in (1, 2):
            with open_executor(ExecutorSettings(kind=kind, workers=workers)) as executor:
                executor.map(jobs)  # warm-up: every worker started, PyBullet imported
                times = []
                for _ in range(3):
                    start = time.perf_counter()
                    executor.map(jobs)
                    times.append(time.perf_counter() - start)
            best = min(times)
            print(f"{kind} workers={workers}: {best:.2f} s, {len(jobs) / best:.2f} robots/s")


if __name__ == "__main__":
    main()
