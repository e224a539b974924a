"""Loading experiments.toml: the paper's protocol, profiles, overrides, stored form."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Literal

import pytest

from revolt.body import BodySettings
from revolt.config import ExperimentConfig, load_config
from revolt.errors import ConfigError
from revolt.evolution import EvolutionSettings
from revolt.executors import ExecutorSettings
from revolt.genotype import GenotypeSettings
from revolt.sim import SimSettings
from revolt.typecheck import settings_from_table

EXPERIMENTS_TOML = Path(__file__).resolve().parents[1] / "experiments.toml"


def test_paper_profile_is_the_papers_protocol() -> None:
    baseline, battery = load_config(EXPERIMENTS_TOML)
    assert (baseline.name, baseline.formulation) == ("baseline", "speed")
    assert (battery.name, battery.formulation) == ("battery", "nsga2")
    for config in (baseline, battery):
        evolution = config.evolution
        assert isinstance(evolution, EvolutionSettings)
        # 100 generations in all: the initial population and 99 bred (the original's 0-99).
        assert (evolution.mu, evolution.lam, evolution.generations) == (100, 100, 99)
        assert (evolution.tournament_k, evolution.crossover_rate, evolution.mutation_rate) == (
            4,
            0.8,
            0.8,
        )
        assert (evolution.survivor_k, evolution.paired) == (2, False)
        assert config.genotype.mutation_mix == "original"
        assert config.repetitions == 10
        assert config.body == BodySettings(max_joints=10, max_bricks=20)
        assert isinstance(config.genotype, GenotypeSettings) and config.genotype.iterations == 3
        simulation = config.simulation
        assert isinstance(simulation, SimSettings)
        assert (simulation.duration, simulation.timestep, simulation.capacity) == (
            60.0,
            0.005,
            3.47,  # calibrated for PyBullet at the paper's ratio (experiments.toml)
        )
        assert (simulation.control_hz, simulation.sample_hz, simulation.power) == (
            8.0,
            5.0,
            "positive",
        )
        assert config.executor == ExecutorSettings(kind="pool", workers=2, timeout=300.0)
    assert baseline.seed == battery.seed == 2021


def test_profiles_scale_the_protocol_down() -> None:
    tiny = load_config(EXPERIMENTS_TOML, "tiny")
    quick = load_config(EXPERIMENTS_TOML, "quick")
    paper = load_config(EXPERIMENTS_TOML, "paper")
    for config in tiny:
        assert (config.evolution.mu, config.evolution.lam, config.evolution.generations) == (
            4,
            4,
            2,
        )
        assert config.repetitions == 1 and config.simulation.duration == 2.0
        assert config.body == BodySettings(max_joints=4, max_bricks=4)
        # What the profile does not touch stays the protocol's.
        assert config.simulation.capacity == 3.47 and config.evolution.tournament_k == 4
    assert all(c.evolution.mu == 12 and c.simulation.duration == 15.0 for c in quick)
    assert all(c.simulation.capacity == 0.87 for c in quick)
    assert [c.formulation for c in tiny] == [c.formulation for c in paper]
    assert paper == load_config(EXPERIMENTS_TOML)


def test_layers_resolve_in_order(tmp_path: Path) -> None:
    path = tmp_path / "experiments.toml"
    path.write_text(
        """
[protocol]
seed = 1
[protocol.evolution]
mu = 10
lam = 10
tournament_k = 2
[protocol.simulation]
duration = 30
[experiments.a]
formulation = "weighted"
weights = [0.25, 0.75]
seed = 5
[experiments.a.evolution]
mu = 20
[experiments.a.simulation]
capacity = 4
[experiments.b]
formulation = "constrained"
energy_limit = 2.5
[profiles.small.evolution]
mu = 6
""",
        encoding="utf-8",
    )
    a, b = load_config(
        path, "small", overrides={"simulation.duration": 3, "executor": {"workers": 7}}
    )
    # experiment over protocol, profile over experiment, overrides over everything.
    assert (a.seed, b.seed) == (5, 1)
    assert a.evolution.mu == 6 and a.evolution.lam == 10
    assert a.evolution.weights == (0.25, 0.75) and a.formulation == "weighted"
    assert b.evolution.energy_limit == 2.5 and b.formulation == "constrained"
    assert (a.simulation.capacity, b.simulation.capacity) == (4.0, 10.0)
    # An int given for a float field is stored as a float.
    assert a.simulation.duration == 3.0 and isinstance(a.simulation.duration, float)
    assert a.executor.workers == b.executor.workers == 7


def test_experiments_are_selected_by_name_in_file_order() -> None:
    names = [c.name for c in load_config(EXPERIMENTS_TOML, experiments=["battery", "baseline"])]
    assert names == ["baseline", "battery"]
    assert [c.name for c in load_config(EXPERIMENTS_TOML, experiments=["battery"])] == ["battery"]


def test_resolved_config_round_trips_through_json() -> None:
    for config in load_config(EXPERIMENTS_TOML, "quick", overrides={"seed": 9}):
        data = json.loads(json.dumps(config.to_dict()))
        assert ExperimentConfig.from_dict(data) == config
        assert data["simulation"]["duration"] == 15.0 and data["seed"] == 9


def test_science_dict_leaves_out_the_executor() -> None:
    (one,) = load_config(EXPERIMENTS_TOML, "tiny", ["battery"], {"executor": {"workers": 1}})
    (two,) = load_config(EXPERIMENTS_TOML, "tiny", ["battery"], {"executor.workers": 8})
    assert one != two
    assert one.science_dict() == two.science_dict()
    assert "executor" not in one.science_dict()
    rebuilt = ExperimentConfig.from_dict(one.science_dict())
    assert rebuilt.executor == ExecutorSettings()
    assert rebuilt.science_dict() == one.science_dict()
    (other_seed,) = load_config(EXPERIMENTS_TOML, "tiny", ["battery"], {"seed": 3})
    assert other_seed.science_dict() != one.science_dict()


def test_from_dict_validates_like_the_file() -> None:
    (config,) = load_config(EXPERIMENTS_TOML, "tiny", ["baseline"])
    data = config.science_dict()
    data["simulation"]["duration"] = -1.0
    with pytest.raises(ConfigError) as caught:
        ExperimentConfig.from_dict(data)
    assert caught.value.key == "config.simulation.duration"


@dataclasses.dataclass(frozen=True)
class _Stand:
    """A settings class with the kinds of field the loader must understand."""

    mode: Literal["a", "b"] = "a"
    pair: tuple[float, float] = (0.0, 1.0)
    many: tuple[int, ...] = ()
    label: str | None = None
    flag: bool = False
    level: float = 1.0

    def __post_init__(self) -> None:
        if self.level > 5:
            raise ConfigError("level", f"at most 5 (got {self.level})")


def test_settings_from_table_checks_generic_field_types() -> None:
    built = settings_from_table(
        _Stand, {"mode": "b", "pair": [1, 2.5], "many": [3, 4], "label": "x", "flag": True}, "s"
    )
    assert built == _Stand(mode="b", pair=(1.0, 2.5), many=(3, 4), label="x", flag=True)
    cases = [
        ({"mode": "c"}, "s.mode", "one of 'a', 'b'"),
        ({"pair": [1]}, "s.pair", "an array of 2 values"),
        ({"many": [1, True]}, "s.many[1]", "an integer (got boolean true)"),
        ({"label": 3}, "s.label", "a string or absent"),
        ({"flag": 1}, "s.flag", "true or false"),
        ({"level": 9}, "s.level", "at most 5"),
        ({"levels": 1}, "s.levels", "unknown key; allowed: flag, label, level, many, mode, pair"),
    ]
    for table, key, problem in cases:
        with pytest.raises(ConfigError) as caught:
            settings_from_table(_Stand, table, "s")
        assert caught.value.key == key
        assert problem in caught.value.problem


def test_an_optional_experiment_runs_only_when_named(tmp_path: Path) -> None:
    path = tmp_path / "e.toml"
    path.write_text(
        '[experiments.baseline]\nformulation = "speed"\n'
        '[experiments.extra]\nformulation = "weighted"\noptional = true\n'
    )
    assert [c.name for c in load_config(path)] == ["baseline"]
    named = load_config(path, experiments=["extra"])
    assert [c.name for c in named] == ["extra"]
    assert "optional" not in json.dumps(named[0].science_dict())
    path.write_text('[experiments.extra]\noptional = "yes"\n')
    with pytest.raises(ConfigError, match=r"experiments\.extra\.optional: true or false"):
        load_config(path)
    path.write_text("[experiments.extra]\noptional = true\n")
    with pytest.raises(ConfigError, match="every experiment is optional"):
        load_config(path)
