"""studies.toml: the paper's protocol at a small scale, and one change per study."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from revolt.config import ExperimentConfig, load_config

REPO = Path(__file__).resolve().parents[1]
SCALE = {"repetitions", "evolution.mu", "evolution.lam", "evolution.generations"}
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
        assert _differences(studies[name], paper[name]) - {"name"} == SCALE


def test_each_study_changes_one_thing_against_its_reference() -> None:
    studies = {c.name: c for c in load_config(REPO / "studies.toml")}
    assert set(studies) == {"baseline", "battery", *STUDIES}
    for name, changed in STUDIES.items():
        reference = studies["baseline" if name.startswith("baseline") else "battery"]
        assert _differences(studies[name], reference) - {"name"} == changed, name
