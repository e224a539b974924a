"""studies.toml: the paper's protocol at a small scale, and one change per study."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path
from typing import Any

import pandas as pd
import pytest

from revolt.config import ExperimentConfig, load_config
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
