"""The original's survivor tournaments, mutation mix and independent experiment streams.

Each is a setting stored with the experiment; a stored config without it means revolt
0.2's behaviour (``revolt.config.LEGACY``), which is checked here too.
"""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from revolt.cli import cli
from revolt.config import ExperimentConfig, load_config
from revolt.evolution import EvolutionSettings, next_generation
from revolt.evolution.individual import Individual
from revolt.evolution.selection import distinct_winners
from revolt.genotype import GenotypeSettings
from revolt.genotype.alphabet import BRAIN_COMMANDS, CATEGORIES, SENSOR
from revolt.genotype.variation import _random_any
from revolt.store import open_store

REPO = Path(__file__).resolve().parent.parent
CONFIG = REPO / "experiments.toml"


def _stored_without(config: ExperimentConfig, section: str, *keys: str) -> ExperimentConfig:
    data = config.science_dict()
    for key in keys:
        del data[section][key]
    return ExperimentConfig.from_stored(data)


# --- survivor tournaments ------------------------------------------------------------------


def test_survivor_tournaments_are_binary_by_default_and_four_is_the_option() -> None:
    config = load_config(CONFIG)[0]
    assert config.evolution.survivor_k == 2 and config.evolution.survivors_k == 2
    assert config.evolution.tournament_k == 4
    assert EvolutionSettings(survivor_k=4).survivors_k == 4
    # A config stored before the setting kept its survivors with the parents' k.
    old = _stored_without(config, "evolution", "survivor_k")
    assert old.evolution.survivor_k is None and old.evolution.survivors_k == 4


def test_the_worst_robots_survive_binary_tournaments_now_and_then_but_not_k_4() -> None:
    # The figures: one of the 10 worst of 200 survives with p ~ 0.04 at k = 2.
    pool = np.arange(200.0)
    share = {}
    for k in (2, 4):
        rng = np.random.default_rng(5)
        kept = [np.sum(distinct_winners(pool, 100, k, rng) < 10) for _ in range(300)]
        share[k] = float(np.mean(kept)) / 10
    assert 0.03 < share[2] < 0.05
    assert share[4] < 0.003


@pytest.mark.parametrize("k", [2, 4])
def test_the_loop_keeps_survivors_by_survivor_k(k: int) -> None:
    # Speeds are the genotypes themselves: the pool's ranks are known, so the share of
    # the worst tenth that survives tells the tournament size the loop used.
    settings = EvolutionSettings(mu=100, lam=100, survivor_k=k, mutation_rate=0.0)
    worst = 0
    for seed in range(12):
        rng = np.random.default_rng(seed)
        parents = [_individual(float(v), i) for i, v in enumerate(rng.permutation(100))]
        result = next_generation(
            parents, 1, settings, _Shift(), _speeds, rng, lambda g, i: f"{g}-{i}"
        )
        pool = sorted([*parents, *result.offspring], key=lambda ind: ind.measures.speed)
        worst_ids = {ind.id for ind in pool[:20]}
        worst += sum(ind.id in worst_ids for ind in result.survivors)
    share = worst / (12 * 20)
    assert (share > 0.02) if k == 2 else (share < 0.005)


class _Measured:
    def __init__(self, speed: float) -> None:
        self.speed = speed
        self.remaining_charge = 0.0
        self.energy = 0.0
        self.valid = True


def _individual(speed: float, index: int) -> Individual[float, _Measured]:
    return Individual(f"0-{index}", speed, (), 0, _Measured(speed))


def _speeds(genotypes: list[float]) -> list[_Measured]:
    return [_Measured(g) for g in genotypes]


class _Shift:
    # Children sit between their parents' speeds (ties are broken by the half).
    def random(self, rng: np.random.Generator) -> float:
        return float(rng.uniform(0, 100))

    def crossover(self, a: float, b: float, rng: np.random.Generator) -> float:
        return (a + b) / 2 + 0.5

    def mutate(self, genes: float, rng: np.random.Generator) -> float:
        return genes


# --- mutation's mix of symbols -------------------------------------------------------------


def _mix(settings: GenotypeSettings, draws: int = 20_000) -> dict[str, float]:
    rng = np.random.default_rng(3)
    counts: Counter[str] = Counter()
    for _ in range(draws):
        symbol = _random_any(rng, settings, settings.sensors)
        if symbol is None:
            counts["nothing"] += 1
            continue
        category = next(
            name for name, symbols in CATEGORIES.items() if symbol.name in (*symbols, SENSOR)
        )
        counts[category] += 1
    return {name: count / draws for name, count in counts.items()}


def test_add_draws_the_originals_five_categories_with_their_weights() -> None:
    mix = _mix(GenotypeSettings())
    # Modules, mounts and moves 1/5 each; 3 of the 6 controller-changing commands are
    # oscillator perturbations (1/10); the rest of that category and all of the
    # controller-moving one (3/10) exist only in the original and add nothing.
    expected = {"module": 0.2, "mount": 0.2, "move": 0.2, "brain": 0.1, "nothing": 0.3}
    assert mix == pytest.approx(expected, abs=0.012)


def test_revolt_0_2s_uniform_mix_is_the_option_and_the_legacy() -> None:
    mix = _mix(GenotypeSettings(mutation_mix="uniform"))
    assert mix == pytest.approx(dict.fromkeys(CATEGORIES, 0.25), abs=0.012)
    old = _stored_without(load_config(CONFIG)[0], "genotype", "mutation_mix")
    assert old.genotype.mutation_mix == "uniform"


def test_an_oscillator_perturbation_from_the_original_mix_carries_a_normal_draw() -> None:
    rng = np.random.default_rng(8)
    drawn = [_random_any(rng, GenotypeSettings(), True) for _ in range(400)]
    brain = [s for s in drawn if s is not None and s.name in BRAIN_COMMANDS]
    assert {s.name for s in brain} == set(BRAIN_COMMANDS)
    values = np.array([s.params[0] for s in brain])
    assert abs(values.mean()) < 0.3 and 0.7 < values.std() < 1.3


# --- random streams ------------------------------------------------------------------------


def _initial_genotypes(tmp_path: Path, paired: bool | None) -> dict[str, list[str]]:
    config = tmp_path / f"streams-{paired}.toml"
    line = "" if paired is None else f"paired = {str(paired).lower()}\n"
    config.write_text(
        "[protocol]\nseed = 4\nrepetitions = 1\n"
        f"[protocol.evolution]\nmu = 4\nlam = 4\ngenerations = 0\n{line}"
        "[protocol.body]\nmax_joints = 4\nmax_bricks = 4\n"
        "[protocol.simulation]\nduration = 1.0\n"
        '[experiments.baseline]\nformulation = "speed"\n'
        '[experiments.battery]\nformulation = "nsga2"\n',
        encoding="utf-8",
    )
    db = tmp_path / f"streams-{paired}.db"
    args = ["evolve", "--config", str(config), "--db", str(db), "--quiet", "--workers", "0"]
    result = CliRunner().invoke(cli, args)
    assert result.exit_code == 0, result.output
    with open_store(db, create=False) as store:
        frame = store.export_frame()
        return {
            name: [store.robot(i).row.genotype_json for i in group["robot_id"]]
            for name, group in frame.groupby("experiment")
        }


def test_two_experiments_draw_their_own_initial_populations_by_default(tmp_path: Path) -> None:
    genotypes = _initial_genotypes(tmp_path, None)
    assert len(genotypes["baseline"]) == len(genotypes["battery"]) == 4
    assert set(genotypes["baseline"]).isdisjoint(genotypes["battery"])
    assert genotypes == _initial_genotypes(tmp_path, False)


def test_paired_experiments_share_their_initial_populations(tmp_path: Path) -> None:
    genotypes = _initial_genotypes(tmp_path, True)
    assert genotypes["baseline"] == genotypes["battery"]
    # A config stored before the setting shared its streams.
    old = _stored_without(load_config(CONFIG)[0], "evolution", "paired")
    assert old.evolution.paired is True
