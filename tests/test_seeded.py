"""An experiment whose initial population is another experiment's final one."""

from __future__ import annotations

from pathlib import Path

from click.testing import CliRunner

from revolt.cli import cli
from revolt.store import open_store

CONFIG = """
[protocol]
seed = 5
repetitions = 1
[protocol.evolution]
mu = 3
lam = 3
generations = 1
[protocol.body]
max_joints = 3
max_bricks = 3
[protocol.simulation]
duration = 0.5
[experiments.baseline]
formulation = "speed"
[experiments.seeded]
formulation = "nsga2"
seed_from = "baseline"
"""


def _write(tmp_path: Path, text: str = CONFIG) -> Path:
    path = tmp_path / "seeded.toml"
    path.write_text(text)
    return path


def _evolve(config: Path, db: Path, *extra: str) -> tuple[int, str]:
    args = ["evolve", "--config", str(config), "--db", str(db), "--quiet", "--workers", "0"]
    result = CliRunner().invoke(cli, [*args, *extra])
    return result.exit_code, result.output


def test_generation_zero_is_the_source_experiments_last_generation(tmp_path: Path) -> None:
    db = tmp_path / "s.db"
    code, output = _evolve(_write(tmp_path), db)
    assert code == 0, output
    with open_store(db, create=False) as store:
        source = store.last_generation(store.runs(store.find_experiment("baseline").id)[0].id)
        seeded_run = store.runs(store.find_experiment("seeded").id)[0]
        frame = store.population_frame(["seeded"])
        first_ids = frame[frame["generation"] == 0]["robot_id"]
        first = [store.robot(i).row for i in first_ids]
        assert store.find_experiment("seeded").config.evolution.seed_from == "baseline"
    assert source is not None and seeded_run.status == "finished"
    assert [r.genotype_json for r in first] == [r.genotype_json for r in source[1]]
    # Re-evaluated under the same settings, so the measures are the stored ones.
    assert [r.measures.speed for r in first] == [r.measures.speed for r in source[1]]


def test_a_missing_source_is_refused_before_anything_is_stored(tmp_path: Path) -> None:
    db = tmp_path / "s.db"
    code, output = _evolve(_write(tmp_path), db, "--experiment", "seeded")
    assert code == 2
    assert (
        output.strip()
        .splitlines()[-1]
        .startswith("Error: experiments.seeded.evolution.seed_from: no experiment 'baseline'")
    )
    assert not db.exists() or not _stored(db)


def _stored(db: Path) -> list[str]:
    with open_store(db, create=False) as store:
        return [e.name for e in store.experiments()]
