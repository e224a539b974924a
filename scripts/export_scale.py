"""A database far beyond the paper's size, and what `revolt export` costs on it.

    nice -n 10 .venv/bin/python scripts/export_scale.py --robots 2000000 --db /tmp/scale.db

`generate` fills a new database through revolt's own schema and row encodings (the
store's `robot_values` and `evaluation_values`, as `save_generation` writes them), with
SQLAlchemy Core bulk inserts, one transaction per run: the paper's two experiments, each
of `--repetitions` runs, each run as many generations of 100 newborns (and their
population and generation rows) as `--robots` asks for. Every robot takes the genotype
and body descriptors of one of the 57 real robots of scripts/evolved.jsonl (cycled:
genotypes of 441 to 1578 characters, what the paper's evolution stores) and measures
drawn from a seeded generator, with the NaN, -0.0 and failed evaluations a real run
stores.

Then `revolt export --format parquet` runs as a child process (`--genotype` adds the
genotype column) and the script prints its peak RSS, wall and CPU time, the sizes of the
database and of the file, and the rows read back from the file. The database and the file
are deleted at the end unless `--keep` is given; `--reuse` exports a database left by an
earlier `--keep` without generating it again.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import subprocess
import sys
import time
from collections.abc import Iterator
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
from sqlalchemy import Connection, create_engine, event, insert, update

from revolt.body import descriptors, develop_json
from revolt.config import ExperimentConfig, load_config
from revolt.measures import Measures
from revolt.store import RobotRow, open_store, robot_id
from revolt.store.models import (
    EvaluationModel,
    GenerationModel,
    PopulationModel,
    RobotModel,
    RunModel,
)
from revolt.store.rows import evaluation_values, robot_values

REPO = Path(__file__).resolve().parents[1]
#: Newborns per generation (the paper's lambda).
BORN = 100
# Rows per executemany: large enough that SQLite's per-statement cost vanishes.
_BATCH = 20_000


@dataclasses.dataclass(frozen=True)
class Template:
    """A real robot whose stored cells a synthetic one copies."""

    genotype: str
    descriptors: dict[str, float]


def templates(config: ExperimentConfig) -> list[Template]:
    """The evolved set's robots, developed under the paper's settings."""
    lines = (REPO / "scripts" / "evolved.jsonl").read_text(encoding="utf-8").splitlines()[1:]
    found = []
    for line in lines:
        if line.strip():
            genotype = json.loads(line)["genotype"]
            robot = develop_json(genotype, config.genotype, config.body)
            found.append(Template(genotype, descriptors(robot.body)))
    return found


def generate(
    db: Path, robots: int, repetitions: int = 10, seed: int = 0, batch: int = _BATCH
) -> int:
    """Fill a new database at ``db`` with about ``robots`` robots; return how many."""
    configs = load_config(REPO / "experiments.toml", "paper")
    per_run = max(1, robots // (len(configs) * repetitions * BORN))
    shapes = templates(configs[0])
    rng = np.random.default_rng(seed)
    stored = 0
    with open_store(db, create=True) as store:
        runs = []
        for config in configs:
            experiment = store.create_experiment(config)
            for repetition in range(repetitions):
                runs.append((config, repetition, store.create_run(experiment, repetition, seed)))
        engine = create_engine(f"sqlite:///{db}")
        # A throwaway file: what a crash would lose does not matter, the speed does.
        event.listen(engine, "connect", lambda c, _: c.execute("PRAGMA synchronous = OFF"))
        for config, repetition, run_id in runs:
            with engine.begin() as connection:
                pending: dict[Any, list[dict[str, Any]]] = {table: [] for table in _TABLES}
                for rows in _run_rows(config.name, repetition, run_id, per_run, shapes, rng):
                    for table, values in rows.items():
                        pending[table].extend(values)
                    if len(pending[_ROBOTS]) >= batch:
                        stored += _flush(connection, pending)
                stored += _flush(connection, pending)
                done = {"generations_done": per_run, "status": "finished"}
                connection.execute(update(RunModel).where(RunModel.id == run_id).values(done))
        engine.dispose()
    return stored


_ROBOTS = RobotModel.__table__
# In the order of their foreign keys: robots before their evaluations and memberships.
_TABLES = (_ROBOTS, EvaluationModel.__table__, PopulationModel.__table__, GenerationModel.__table__)


def _flush(connection: Connection, pending: dict[Any, list[dict[str, Any]]]) -> int:
    """Insert the pending rows of every table (one executemany each); return the robots."""
    robots = len(pending[_ROBOTS])
    for table in _TABLES:
        if pending[table]:
            connection.execute(insert(table), pending[table])  # type: ignore[arg-type]
            pending[table] = []
    return robots


def _run_rows(
    experiment: str,
    repetition: int,
    run_id: int,
    generations: int,
    shapes: list[Template],
    rng: np.random.Generator,
) -> Iterator[dict[Any, list[dict[str, Any]]]]:
    """Every row one run stores, one generation at a time: {table: rows}.

    The robot and evaluation rows are the store's own encodings (``robot_values``,
    ``evaluation_values``) of a few real robots and drawn evaluations, with the
    per-robot cells (id, birth, parents, measures) then set robot by robot: encoding
    two million rows one by one would take longer than the export it prepares.
    """
    robots = [robot_values(run_id, 0, 0, _robot(shape, rng)) for shape in shapes]
    evaluations = [evaluation_values(_robot(shapes[0], rng)) for _ in range(256)]
    previous: list[str] = []
    for generation in range(generations):
        born = [robot_id(experiment, repetition, generation, i) for i in range(BORN)]
        draws = _draws(rng, len(robots))
        robot_rows, evaluation_rows = [], []
        for i, rid in enumerate(born):
            parents = [previous[j] for j in draws["parents"][i]] if previous else []
            robot = dict(robots[draws["shape"][i]], id=rid, born=generation, ordinal=i)
            robot["parents"] = json.dumps(parents)
            robot_rows.append(robot)
            evaluation = dict(evaluations[draws["pose"][i]], robot_id=rid)
            evaluation.update({name: draws[name][i] for name in _DRAWN})
            evaluation["failure"] = "core left the ground" if not draws["valid"][i] else None
            evaluation_rows.append(evaluation)
        members = [
            {"run_id": run_id, "generation": generation, "position": position, "robot_id": rid}
            for position, rid in enumerate(born)
        ]
        yield {
            _ROBOTS: robot_rows,
            EvaluationModel.__table__: evaluation_rows,
            PopulationModel.__table__: members,
            GenerationModel.__table__: [_generation(run_id, generation, rng)],
        }
        previous = born


# The evaluation cells drawn per robot (the final pose and extra record are copied).
_DRAWN = ("speed", "remaining_charge", "energy", "balance", "lifetime", "depleted", "valid")
_CAPACITY = 3.47


def _draws(rng: np.random.Generator, shapes: int) -> dict[str, list[Any]]:
    """One generation's measures, as a real run stores them: 2% failed evaluations
    (speed and charge 0, energy the capacity), some NaN balances."""
    valid = rng.random(BORN) >= 0.02
    energy = np.where(valid, rng.uniform(0.0, _CAPACITY, BORN), _CAPACITY)
    balance = np.where(valid, rng.uniform(size=BORN), 0.0)
    balance[rng.random(BORN) < 0.002] = np.nan
    return {
        "speed": np.where(valid, rng.gamma(2.0, 0.8, BORN), 0.0).tolist(),
        "remaining_charge": (_CAPACITY - energy).tolist(),
        "energy": energy.tolist(),
        # SQLite stores NaN as NULL, which the store reads back as NaN.
        "balance": [None if np.isnan(b) else b for b in balance.tolist()],
        "lifetime": np.where(valid, 60.0, rng.uniform(0.0, 60.0, BORN)).tolist(),
        "depleted": (energy > 3.4).tolist(),
        "valid": valid.tolist(),
        "parents": rng.integers(0, BORN, (BORN, 2)).tolist(),
        "shape": rng.integers(0, shapes, BORN).tolist(),
        "pose": rng.integers(0, 256, BORN).tolist(),
    }


def _robot(shape: Template, rng: np.random.Generator) -> RobotRow:
    """A template's robot with drawn measures, final pose and extra record, as stored."""
    energy = float(rng.uniform(0.0, _CAPACITY))
    measures = Measures(
        speed=float(rng.gamma(2.0, 0.8)),
        remaining_charge=_CAPACITY - energy,
        energy=energy,
        balance=float(rng.uniform()),
        lifetime=60.0,
        depleted=False,
        valid=True,
        failure=None,
        final_pose=tuple(float(v) for v in rng.normal(size=7)),  # type: ignore[arg-type]
    )
    extra = {
        "cpu_s": float(rng.gamma(2.0, 0.3)),
        "reused": bool(rng.random() < 0.4),
        "key": rng.bytes(32).hex(),
        "sum": rng.bytes(32).hex(),
    }
    return RobotRow("r", shape.genotype, (), 0, measures, shape.descriptors, extra)


def _generation(run_id: int, index: int, rng: np.random.Generator) -> dict[str, Any]:
    """A generation row with statistics of the size a real one stores."""
    names = ("speed", "remaining_charge", "energy")
    stats = {f"{n}_{q}": float(rng.uniform()) for n in names for q in ("min", "q1", "median")}
    stats.update({f"{n}_{q}": float(rng.uniform()) for n in names for q in ("q3", "max")})
    stats.update(cpu_s=float(rng.uniform(30, 60)), reused=40.0, valid=98.0, size=100.0)
    return {
        "run_id": run_id,
        "index": index,
        "hypervolume": float(rng.uniform(0, 10)),
        "median_speed": stats["speed_median"],
        "median_charge": stats["remaining_charge_median"],
        "best_speed": stats["speed_max"],
        "stats": json.dumps(stats, sort_keys=True),
        "wall_time": float(rng.uniform(30, 60)),
        "evaluations": BORN,
        "committed": datetime.now(UTC),
    }


@dataclasses.dataclass(frozen=True)
class Cost:
    """What one child process took: peak RSS (MB), wall and CPU seconds, its exit code."""

    rss_mb: float
    wall_s: float
    cpu_s: float
    code: int


def measure(command: list[str]) -> Cost:
    """Run ``command`` and take its own resource usage (``wait4``: this child alone)."""
    started = time.perf_counter()
    child = subprocess.Popen(command)
    _, status, usage = os.wait4(child.pid, 0)
    child.returncode = os.waitstatus_to_exitcode(status)
    wall = time.perf_counter() - started
    # ru_maxrss is in KiB on Linux.
    return Cost(usage.ru_maxrss / 1024, wall, usage.ru_utime + usage.ru_stime, child.returncode)


def export_command(db: Path, out: Path, genotype: bool, chunk_size: int | None) -> list[str]:
    """`revolt export --format parquet` as a child process of this Python."""
    command = [sys.executable, "-m", "revolt", "export", "--db", str(db), "--format", "parquet"]
    command += ["--out", str(out), "--force"]
    if genotype:
        command.append("--genotype")
    if chunk_size is not None:
        command += ["--chunk-size", str(chunk_size)]
    return command


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", type=int, default=2_000_000)
    parser.add_argument("--repetitions", type=int, default=10, help="per experiment")
    parser.add_argument("--db", type=Path, default=Path("/tmp/revolt-scale.db"))
    parser.add_argument("--out", type=Path, default=None, help="default: beside --db")
    parser.add_argument("--genotype", action="store_true", help="export the genotypes too")
    parser.add_argument("--chunk-size", type=int, default=None, help="revolt's default")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--reuse", action="store_true", help="export an existing --db")
    parser.add_argument("--keep", action="store_true", help="keep the database and the file")
    args = parser.parse_args()
    out = args.out or args.db.with_suffix(".parquet")
    try:
        if not args.reuse:
            if args.db.exists():
                parser.error(f"{args.db} exists: remove it or give --reuse")
            started = time.perf_counter()
            stored = generate(args.db, args.robots, args.repetitions, args.seed)
            print(f"generated {stored} robots in {time.perf_counter() - started:.0f} s")
        print(f"database: {args.db.stat().st_size / 1e6:.0f} MB")
        cost = measure(export_command(args.db, out, args.genotype, args.chunk_size))
        if cost.code != 0:
            sys.exit(f"export failed with exit code {cost.code}")
        _report(cost, out)
    finally:
        if not args.keep:
            companions = [args.db.with_name(args.db.name + end) for end in ("-wal", "-shm")]
            for path in (args.db, out, *companions):
                path.unlink(missing_ok=True)


def _report(cost: Cost, out: Path) -> None:
    import pyarrow.parquet as pq

    meta = pq.ParquetFile(out).metadata
    print(
        f"export: peak RSS {cost.rss_mb:.0f} MB, wall {cost.wall_s:.0f} s, CPU {cost.cpu_s:.0f} s"
    )
    print(f"parquet: {out.stat().st_size / 1e6:.0f} MB, {meta.num_rows} rows read back")
    print(f"  {meta.num_row_groups} row groups, {meta.num_columns} columns")


if __name__ == "__main__":
    main()
