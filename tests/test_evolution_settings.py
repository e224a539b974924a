"""EvolutionSettings: the paper's defaults and a ConfigError naming each bad field."""

from __future__ import annotations

import dataclasses

import pytest

from revolt.errors import ConfigError
from revolt.evolution import EvolutionSettings


def test_defaults_are_the_papers_protocol() -> None:
    settings = EvolutionSettings()
    assert (settings.mu, settings.lam, settings.generations) == (100, 100, 100)
    assert settings.tournament_k == 4
    assert (settings.crossover_rate, settings.mutation_rate) == (0.8, 0.8)
    assert (settings.formulation, settings.survivors) == ("speed", "tournament")


def test_settings_are_frozen() -> None:
    with pytest.raises(dataclasses.FrozenInstanceError):
        EvolutionSettings().mu = 3  # type: ignore[misc]


def test_pairs_given_as_lists_become_tuples() -> None:
    settings = EvolutionSettings(weights=[1, 3], hypervolume_reference=[0, -1])  # type: ignore[arg-type]
    assert settings.weights == (1.0, 3.0)
    assert settings.hypervolume_reference == (0.0, -1.0)
    hash(settings)


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("mu", 0, ">= 1"),
        ("mu", 2.5, "integer"),
        ("mu", True, "integer"),
        ("lam", -1, ">= 1"),
        ("generations", -1, ">= 0"),
        ("tournament_k", 0, ">= 1"),
        ("tournament_k", 101, "at most mu"),
        ("crossover_rate", 1.5, "between 0 and 1"),
        ("mutation_rate", -0.1, "between 0 and 1"),
        ("mutation_rate", "high", "finite number"),
        ("formulation", "battery", "'speed', 'nsga2', 'weighted', 'constrained'"),
        ("survivors", "roulette", "'tournament', 'truncation'"),
        ("weights", (1.0,), "pair"),
        ("weights", (-1.0, 2.0), "non-negative"),
        ("weights", (0.0, 0.0), "not both 0"),
        ("energy_limit", -2.0, ">= 0"),
        ("energy_limit", float("nan"), "finite"),
        ("hypervolume_reference", (0.0, float("inf")), "finite"),
        ("tournament", "roulette", "'revolve', 'distinct'"),
        ("parent_fitness", "charge", "'speed', 'formulation'"),
    ],
)
def test_a_bad_value_names_its_field(field: str, value: object, message: str) -> None:
    with pytest.raises(ConfigError) as caught:
        EvolutionSettings(**{"tournament": "distinct", field: value})  # type: ignore[arg-type]
    assert caught.value.key == field
    assert message in str(caught.value)
    assert "\n" not in str(caught.value)
