"""Distinct bodies in the last stored generation of every run of a database.

    .venv/bin/python scripts/distinct_bodies.py --db survivor-k.db

A body is what a genotype develops into, brain left out: two members whose genotypes
differ only in oscillator parameters or in symbols that never take effect count once.
Prints one line per experiment and repetition, and each experiment's mean.
"""

from __future__ import annotations

import argparse

from revolt.analysis.bodies import rebuild
from revolt.store import open_store


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--db", required=True, help="SQLite file or SQLAlchemy URL")
    args = parser.parse_args()
    with open_store(args.db, create=False) as store:
        members = store.population_frame()
        configs = store.experiment_configs()
        last = members[
            members["generation"]
            == members.groupby(["experiment", "repetition"])["generation"].transform("max")
        ]
        for experiment, runs in last.groupby("experiment"):
            counts = []
            for repetition, rows in runs.groupby("repetition"):
                genotypes = [store.robot(str(i)).row.genotype_json for i in rows["robot_id"]]
                bodies = {repr(rebuild(g, configs[str(experiment)]).body) for g in genotypes}
                counts.append(len(bodies))
                generation = int(rows["generation"].iloc[0])
                print(
                    f"{experiment} rep {repetition} generation {generation}: "
                    f"{len(bodies)} distinct bodies of {len(rows)} members"
                )
            print(f"{experiment}: mean {sum(counts) / len(counts):.1f} distinct bodies")


if __name__ == "__main__":
    main()
