"""What a driver starts from: another experiment's final population (``seed_from``) and
the outcomes the database already knows (the cache).

Everything here runs before anything is written: a ``seed_from`` source must be stored or
evolved earlier in the same config, and the stored cells the driver starts from must read
back, so that a wrong name or a damaged cell leaves the database (or its absence) as it was.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from revolt.config import ExperimentConfig, experiment_key
from revolt.errors import ConfigError
from revolt.executors.cache import PhenotypeCache
from revolt.genotype import Genotype
from revolt.store import Store
from revolt.store.cells import decode_genotype

__all__ = ["check_seed_genotypes", "check_seed_sources", "seed_genotypes", "seeded_cache"]


def check_seed_sources(
    configs: Sequence[ExperimentConfig], stored: Callable[[str], bool], label: str
) -> None:
    """An experiment seeded from another needs that one stored (``stored(name)``), or
    evolved before it in ``configs``; ``label`` names the database in the message."""
    earlier: set[str] = set()
    for config in configs:
        source = config.evolution.seed_from
        if source is not None and source not in earlier and not stored(source):
            raise ConfigError(
                f"{experiment_key(config.name)}.evolution.seed_from",
                f"no experiment {source!r} in {label} or earlier in the config",
            )
        earlier.add(config.name)


def check_seed_genotypes(store: Store, config: ExperimentConfig) -> None:
    """Read the stored genotypes a new experiment would start from (they must decode)."""
    source = config.evolution.seed_from
    if source is None or store.find_experiment(config.name) is not None:
        return
    found = store.find_experiment(source)
    for repetition in range(config.repetitions):
        run = store.find_run(found.id, repetition) if found is not None else None
        if run is not None and run.status == "finished":
            seed_genotypes(store, config, repetition)


def seed_genotypes(
    store: Store, config: ExperimentConfig, repetition: int
) -> list[Genotype] | None:
    """Generation 0's genotypes when the experiment is seeded from another (else None)."""
    source = config.evolution.seed_from
    if source is None:
        return None
    key = f"{experiment_key(config.name)}.evolution.seed_from"
    found = store.find_experiment(source)
    run = store.find_run(found.id, repetition) if found is not None else None
    if run is None or run.status != "finished":
        raise ConfigError(key, f"experiment {source!r} has no finished repetition {repetition}")
    last = store.last_generation(run.id)
    members = last[1] if last is not None else []
    if len(members) < config.evolution.mu:
        raise ConfigError(
            key,
            f"{source!r} repetition {repetition} keeps {len(members)} robots, fewer than "
            f"mu = {config.evolution.mu}",
        )
    return [decode_genotype(row.genotype_json, row.id) for row in members]


def seeded_cache(
    store: Store, configs: Sequence[ExperimentConfig], notice: Callable[[str], None]
) -> PhenotypeCache | None:
    """The driver's cache, seeded with what the database already simulated (or None).

    Stored outcomes whose measures no longer match their checksum are left out (their
    robots are simulated again) and reported once through ``notice``.
    """
    if not any(config.executor.cache for config in configs):
        return None
    cache = PhenotypeCache()
    damaged = cache.seed(store.known_outcomes())
    if damaged:
        shown = ", ".join(damaged[:3]) + (", ..." if len(damaged) > 3 else "")
        notice(
            f"{len(damaged)} stored outcome(s) no longer match their checksum ({shown}): "
            f"{store.label} was edited or damaged there; their robots are simulated again "
            "instead of reused"
        )
    return cache
