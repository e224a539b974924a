"""studies.toml: the paper's protocol at a small scale, and one change per study."""

from __future__ import annotations

import dataclasses
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
from helpers import cli

from revolt.config import ExperimentConfig, load_config
from revolt.executors import EvalTask
from revolt.replay import energy_split
from revolt.sim import simulate
from revolt.store import open_store

REPO = Path(__file__).resolve().parents[1]
SCALE = {"repetitions", "evolution.mu", "evolution.lam", "evolution.generations"}
#: And what the documented studies ran with that revolt's defaults have changed since:
#: MuJoCo's integrator and servo references, survivor tournaments of k = 4, shared streams
#: and revolt 0.2's mutation mix.
RECORDED = {
    "simulation.mujoco_integrator",
    "simulation.mujoco_reference",
    "evolution.survivor_k",
    "evolution.paired",
    "genotype.mutation_mix",
}
#: Each study and what it changes against the reference of its formulation.
STUDIES = {
    "battery-seeded": {"evolution.seed_from"},
    "baseline-duration": {"simulation.speed_time"},
    "battery-duration": {"simulation.speed_time"},
    "baseline-unbounded": {"simulation.capacity"},
    "battery-unbounded": {"simulation.capacity"},
    "battery-parents": {"evolution.parent_fitness"},
    "weighted": {"evolution.formulation"},
    "constrained": {"evolution.formulation", "evolution.energy_limit"},
    "baseline-long": {"repetitions", "evolution.generations"},
    "battery-long": {"repetitions", "evolution.generations"},
}


def _flat(config: ExperimentConfig) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in config.science_dict().items():
        if isinstance(value, dict):
            out.update({f"{key}.{k}": v for k, v in value.items()})
        else:
            out[key] = value
    return out


def _differences(a: ExperimentConfig, b: ExperimentConfig) -> set[str]:
    left, right = _flat(a), _flat(b)
    return {key for key in left.keys() | right.keys() if left.get(key) != right.get(key)}


def test_the_references_are_the_mujoco_protocol_at_a_smaller_scale() -> None:
    paper = {c.name: c for c in load_config(REPO / "experiments.toml", "paper-mujoco")}
    studies = {c.name: c for c in load_config(REPO / "studies.toml")}
    for name in ("baseline", "battery"):
        assert _differences(studies[name], paper[name]) - {"name"} == SCALE | RECORDED


def test_each_study_changes_one_thing_against_its_reference() -> None:
    studies = {c.name: c for c in load_config(REPO / "studies.toml")}
    assert set(studies) == {"baseline", "battery", *STUDIES}
    for name, changed in STUDIES.items():
        reference = studies["baseline" if name.startswith("baseline") else "battery"]
        assert _differences(studies[name], reference) - {"name"} == changed, name


def test_the_studies_script_summarises_a_real_database(
    tiny_evolved_db: Path, tmp_path: Path
) -> None:
    script = REPO / "scripts" / "studies.py"
    out = tmp_path / "out"
    command = [sys.executable, str(script), "--db", str(tiny_evolved_db), "--out", str(out)]
    done = subprocess.run([*command, "--generation", "1"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    with open_store(tiny_evolved_db, create=False) as store:
        exported = store.export_frame()
        population = store.population_frame()
    final = pd.read_csv(out / "final.csv").set_index("experiment")
    costs = pd.read_csv(out / "costs.csv").set_index("experiment")
    for name, rows in exported.groupby("experiment"):
        kept = rows[rows["born"] <= 1]
        assert costs.loc[name, "evaluations"] == len(kept)
        members = population[(population["experiment"] == name) & (population["generation"] == 1)]
        valid = members[members["valid"].astype(bool)]
        assert final.loc[name, "generation"] == 1
        assert final.loc[name, "speed_median"] == pytest.approx(valid["speed"].median())
    assert costs["reused_share"].between(0, 1).all()
    # Only a run whose every robot came from the cache costs no CPU time.
    assert ((costs["cpu_hours"] > 0) == (costs["reused_share"] < 1)).all()
    curves = pd.read_csv(out / "exploration.csv")
    assert curves["generation"].max() == 1
    assert (out / "exploration.png").stat().st_size > 0


#: beyond.toml's studies and what each changes against the reference of its formulation.
BEYOND = {
    "battery-smsemoa": {"evolution.formulation"},  # its reference point is the default
    "battery-nsga3": {"evolution.formulation"},
    # the heading (0 degrees) and the amplitude (2 cm) are the defaults, written out
    "baseline-directed": {"task.kind"},
    "battery-directed": {"task.kind"},
    "baseline-rough": {"task.terrain", "task.terrain_seed"},
    "battery-rough": {"task.terrain", "task.terrain_seed"},
    "baseline-electrical": {"simulation.power", "simulation.capacity"},
    "battery-electrical": {"simulation.power", "simulation.capacity"},
}


def _beyond_differences(a: ExperimentConfig, b: ExperimentConfig) -> set[str]:
    """:func:`_differences`, reading the settings a config stores only when they are used
    (the task's, the electrical servo's constants) from the settings themselves."""
    changed = _differences(a, b) - {"name"}
    changed = {key for key in changed if not key.startswith(("task.", "simulation.electrical_"))}
    task_a, task_b = dataclasses.asdict(a.task), dataclasses.asdict(b.task)
    return changed | {f"task.{key}" for key in task_a if task_a[key] != task_b[key]}


def test_beyond_references_are_the_mujoco_protocol_with_todays_defaults() -> None:
    paper = {c.name: c for c in load_config(REPO / "experiments.toml", "paper-mujoco")}
    beyond = {c.name: c for c in load_config(REPO / "beyond.toml")}
    for name in ("baseline", "battery"):
        assert _differences(beyond[name], paper[name]) - {"name"} == SCALE


def test_each_beyond_study_changes_one_thing_against_its_reference() -> None:
    beyond = {c.name: c for c in load_config(REPO / "beyond.toml")}
    assert set(beyond) == {"baseline", "battery", *BEYOND}
    for name, changed in BEYOND.items():
        reference = beyond["baseline" if name.startswith("baseline") else "battery"]
        assert _beyond_differences(beyond[name], reference) == changed, name


def _final_valid(db: Path) -> pd.DataFrame:
    with open_store(db, create=False) as store:
        population = store.population_frame()
    last = population[population["generation"] == population["generation"].max()]
    return last[last["valid"].astype(bool)]


def test_the_measure_study_script_compares_two_databases(
    tiny_evolved_db: Path, tmp_path: Path
) -> None:
    script, out = REPO / "scripts" / "measure_study.py", tmp_path / "out"
    dbs = ["--db", f"positive={tiny_evolved_db}", "--db", f"original={tiny_evolved_db}"]
    done = subprocess.run(
        [sys.executable, str(script), *dbs, "--out", str(out)], capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr
    summary = pd.read_csv(out / "per_repetition.csv")
    final = _final_valid(tiny_evolved_db)
    for (measure, name), rows in summary.groupby(["measure", "experiment"]):
        robots = final[final["experiment"] == name]
        assert rows["median_speed"].tolist() == [pytest.approx(robots["speed"].median())]
        dry = (robots["remaining_charge"] <= 0).mean()
        assert rows["ran_dry"].tolist() == [pytest.approx(dry)], measure
    tests = pd.read_csv(out / "tests.csv")
    between = tests[tests["comparison"] == "positive vs original"]
    # The same database under both labels: every paired difference is zero.
    assert (between["difference"] == 0).all() and len(between) == 8
    assert (out / "study.md").read_text().startswith("| measure |")


def test_the_measure_study_compares_a_baseline_only_database(
    tiny_evolved_db: Path, tmp_path: Path
) -> None:
    # The survivor study's k = 4 database holds the baseline only.
    only = tmp_path / "baseline.db"
    evolve = ["evolve", "--config", REPO / "experiments.toml", "--profile", "tiny"]
    ran = cli(*evolve, "--quiet", "--experiment", "baseline", "--db", only)
    assert ran.exit_code == 0, ran.output
    script, out = REPO / "scripts" / "measure_study.py", tmp_path / "out"
    dbs = ["--db", f"k2={tiny_evolved_db}", "--db", f"k4={only}"]
    done = subprocess.run(
        [sys.executable, str(script), *dbs, "--out", str(out)], capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr
    tests = pd.read_csv(out / "tests.csv").set_index("value")
    # The same seed and config: the baseline's values are equal, so every difference is 0.
    assert tests.loc["baseline bodies", "difference"] == 0
    assert tests.loc["baseline median_speed", "difference"] == 0
    assert tests.loc["battery median_speed", "test"].startswith("not computed")


def test_the_transfer_study_simulates_the_final_robots_on_the_other_engine(
    tiny_evolved_db: Path, tmp_path: Path
) -> None:
    script, out = REPO / "scripts" / "transfer_study.py", tmp_path / "out"
    args = ["--db", str(tiny_evolved_db), "--engine", "mujoco", "--capacity", "0.76"]
    done = subprocess.run(
        [sys.executable, str(script), *args, "--out", str(out)], capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr
    summary = pd.read_csv(out / "per_repetition.csv").set_index(["engine", "experiment"])
    final = _final_valid(tiny_evolved_db)
    with open_store(tiny_evolved_db, create=False) as store:
        configs = store.experiment_configs()
    for name in ("baseline", "battery"):
        robots = final[final["experiment"] == name]
        assert summary.loc[("pybullet", name), "median_speed"] == robots["speed"].median()
        config = configs[name]
        mujoco = dataclasses.replace(config.simulation, engine="mujoco", capacity=0.76)
        on_mujoco = dataclasses.replace(config, simulation=mujoco)
        with open_store(tiny_evolved_db, create=False) as store:
            genotypes = [store.robot(robot_id).row.genotype_json for robot_id in robots["robot_id"]]
        speeds = []
        for genotype in genotypes:
            task = EvalTask.of(on_mujoco, genotype)
            measures = simulate(task.job(task.develop()))
            speeds += [measures.speed] if measures.valid else []
        assert summary.loc[("mujoco", name), "median_speed"] == pytest.approx(np.median(speeds))
    tests = pd.read_csv(out / "tests.csv")
    assert "pybullet vs mujoco (battery)" in set(tests["comparison"])
    again = subprocess.run(
        [
            sys.executable,
            str(script),
            "--db",
            str(tiny_evolved_db),
            "--engine",
            "pybullet",
            "--capacity",
            "3.47",
            "--out",
            str(tmp_path / "same"),
        ],
        capture_output=True,
        text=True,
    )
    assert again.returncode != 0 and "simulated on pybullet already" in again.stderr
    none = subprocess.run(
        [sys.executable, str(script), *args, "--repetitions", "0", "--out", str(tmp_path / "0")],
        capture_output=True,
        text=True,
    )
    assert none.returncode != 0 and "no finished repetition" in none.stderr


def test_the_beyond_study_script_tests_what_the_database_holds(
    tiny_evolved_db: Path, tmp_path: Path
) -> None:
    script, out = REPO / "scripts" / "beyond_study.py", tmp_path / "out"
    command = [sys.executable, str(script), "--db", str(tiny_evolved_db), "--out", str(out)]
    done = subprocess.run([*command, "--fast", "0"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    summary = pd.read_csv(out / "per_repetition.csv").set_index("experiment")
    final = _final_valid(tiny_evolved_db)
    for name in ("baseline", "battery"):
        robots = final[final["experiment"] == name]
        assert summary.loc[name, "joints"] == robots["joints"].median()
        moving = robots.drop_duplicates(["speed", "remaining_charge"])
        assert summary.loc[name, "front_fast"] <= (moving["speed"] > 0).sum()
    tests = pd.read_csv(out / "tests.csv")
    # Only the reference question has both its experiments; the others are skipped.
    assert tests["pair"].unique().tolist() == ["battery vs baseline"]
    assert tests["p"].notna().all() and len(tests) == 3
    notes = [line for line in done.stdout.splitlines() if line.startswith("skipped ")]
    assert len(notes) == 7 and any("battery-nsga3 not in the databases" in n for n in notes)
    assert (out / "study.md").read_text().count("- skipped ") == 7


def _tiny_beyond(folder: Path) -> Path:
    """beyond.toml at the smallest scale that still evolves: 2 repetitions of mu = 4, one
    generation, 2 s runs."""
    text = (REPO / "beyond.toml").read_text()
    for old, new in [
        ("repetitions = 5", "repetitions = 2"),
        ("mu = 20", "mu = 4"),
        ("lam = 20", "lam = 4"),
        ("generations = 50", "generations = 1"),
        ("duration = 60.0", "duration = 2.0"),
    ]:
        assert text.count(old) == 1, old
        text = text.replace(old, new)
    path = folder / "beyond.toml"
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def beyond_dbs(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """The electrical pair of beyond.toml in one database, `battery` in another."""
    folder = tmp_path_factory.mktemp("beyond")
    config = _tiny_beyond(folder)
    dbs = (folder / "electrical.db", folder / "battery.db")
    chosen = (("battery-electrical", "baseline-electrical"), ("battery",))
    for db, names in zip(dbs, chosen, strict=True):
        picked = [arg for name in names for arg in ("--experiment", name)]
        done = cli("evolve", "--config", config, "--db", db, *picked, "--workers", "0", "--quiet")
        assert done.exit_code == 0, done.output
    return dbs


def _beyond(*args: str | Path) -> subprocess.CompletedProcess[str]:
    script = REPO / "scripts" / "beyond_study.py"
    return subprocess.run(
        [sys.executable, str(script), *map(str, args)], capture_output=True, text=True
    )


def test_the_beyond_study_reads_several_databases_and_splits_the_energy(
    beyond_dbs: tuple[Path, Path], tmp_path: Path
) -> None:
    electrical, battery = beyond_dbs
    out = tmp_path / "out"
    done = _beyond("--db", electrical, "--db", battery, "--out", out, "--energy-split")
    assert done.returncode == 0, done.stderr
    assert "runs re-simulated" in done.stderr
    summary = pd.read_csv(out / "per_repetition.csv")
    assert sorted(set(summary["experiment"])) == [
        "baseline-electrical",
        "battery",
        "battery-electrical",
    ]
    assert len(summary) == 6 and summary["holding_share"].between(0, 1).all()
    # Each repetition's value is the median over its final valid robots, by replay.
    for db in beyond_dbs:
        final = _final_valid(db)
        with open_store(db, create=False) as store:
            splits = energy_split(store, final["robot_id"].astype(str).tolist())
        for (name, repetition), robots in final.groupby(["experiment", "repetition"]):
            shares = [splits[str(i)].shares()["holding"] for i in robots["robot_id"]]
            row = summary[(summary["experiment"] == name) & (summary["repetition"] == repetition)]
            assert row["holding_share"].tolist() == [pytest.approx(float(np.median(shares)))]
    tests = pd.read_csv(out / "tests.csv")
    # The two questions whose experiments are stored, each with the holding share.
    assert set(tests["pair"]) == {
        "battery-electrical vs baseline-electrical",
        "battery-electrical vs battery",
    }
    holding = tests[tests["value"] == "holding_share"]
    assert len(holding) == 2 and holding["p"].notna().all()
    # Without the flag nothing is re-simulated and there is no holding share.
    plain = _beyond("--db", electrical, "--db", battery, "--out", tmp_path / "plain")
    assert plain.returncode == 0 and "re-simulated" not in plain.stderr
    assert "holding_share" not in pd.read_csv(tmp_path / "plain" / "per_repetition.csv")


def test_an_experiment_in_two_databases_is_an_error_naming_it(
    beyond_dbs: tuple[Path, Path], tmp_path: Path
) -> None:
    electrical, battery = beyond_dbs
    copy = tmp_path / "copy.db"
    shutil.copyfile(battery, copy)
    done = _beyond("--db", electrical, "--db", battery, "--db", copy, "--out", tmp_path / "out")
    assert done.returncode == 2 and not (tmp_path / "out").exists()
    last = done.stderr.strip().splitlines()[-1]
    assert "experiment 'battery' is in both" in last and str(copy) in last, done.stderr
