"""Write the evolved-population benchmark set: robots evolution makes, plus random ones.

Random genotypes are far cheaper to simulate than what evolution converges on (long
limbs, many contacts), so throughput is measured on the final populations of a real run.
The set is ``scripts/evolved.jsonl``: a first line that says how it was made, then one
line per robot (``source``, ``robot_id``, ``genotype`` as its JSON text).

Make it again whenever the body, the development rules or the genotype change, from a
run of the current revolt:

    .venv/bin/revolt evolve --config experiments.toml --profile repro --db repro.db
    .venv/bin/python scripts/evolved_set.py --db repro.db --out scripts/evolved.jsonl

Distinct robots only (by their simulation key): a final population holds many copies.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from revolt import __version__
from revolt.config import ExperimentConfig
from revolt.executors import EvalTask
from revolt.executors.cache import job_key
from revolt.genotype import random_genotype, to_json
from revolt.store import ExperimentRecord, Store, open_store


def final_robots(db: Path, per_experiment: int) -> tuple[list[dict[str, str]], ExperimentConfig]:
    """Up to ``per_experiment`` distinct robots of each experiment's final populations,
    taken from the repetitions in turn, and the config of the first experiment (for the
    random genotypes)."""
    rows: list[dict[str, str]] = []
    with open_store(db, create=False) as store:
        for experiment in store.experiments():
            per_run = [
                _distinct_final(store, experiment, run.id) for run in store.runs(experiment.id)
            ]
            seen: set[str] = set()
            for rank in range(max(map(len, per_run), default=0)):
                for members in per_run:
                    if rank >= len(members) or len(seen) >= per_experiment:
                        continue
                    key, row_id, genotype = members[rank]
                    if key in seen:
                        continue
                    seen.add(key)
                    source = f"{experiment.name} final"
                    rows.append({"source": source, "robot_id": row_id, "genotype": genotype})
        config = store.experiments()[0].config
    return rows, config


def _distinct_final(
    store: Store, experiment: ExperimentRecord, run_id: int
) -> list[tuple[str, str, str]]:
    """(key, id, genotype) of a run's last generation, one per distinct robot, in order."""
    last = store.last_generation(run_id)
    found: dict[str, tuple[str, str, str]] = {}
    for row in [] if last is None else last[1]:
        task = EvalTask.of(experiment.config, row.genotype_json)
        key = job_key(task.job(task.develop()))
        found.setdefault(key, (key, row.id, row.genotype_json))
    return list(found.values())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--db", type=Path, required=True, help="a finished run")
    parser.add_argument("--out", type=Path, default=Path("scripts/evolved.jsonl"))
    parser.add_argument("--per-experiment", type=int, default=25)
    parser.add_argument("--random", type=int, default=10, help="random genotypes added")
    parser.add_argument("--seed", type=int, default=0, help="seed of the random ones")
    args = parser.parse_args()
    rows, config = final_robots(args.db, args.per_experiment)
    rng = np.random.default_rng(args.seed)
    for k in range(args.random):
        genotype = to_json(random_genotype(rng, config.genotype))
        rows.append({"source": "random", "robot_id": f"random-{k}", "genotype": genotype})
    header = {
        "revolt": __version__,
        "made_from": args.db.name,
        "robots": len(rows),
        "remake": "scripts/evolved_set.py --db RUN.db (after a change to the body or genotype)",
    }
    with args.out.open("w", encoding="utf-8") as handle:
        handle.write(json.dumps(header) + "\n")
        for row in rows:
            handle.write(json.dumps(row) + "\n")
    print(f"wrote {len(rows)} robots to {args.out}")


if __name__ == "__main__":
    main()
