"""Database -> analysis frames: the only part of the analysis that touches the store."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import pandas as pd

from revolt.analysis.data import AnalysisData, GenotypeLookup
from revolt.analysis.videos import RecordLookup
from revolt.errors import UsageError
from revolt.store import Store


def load_analysis(
    store: Store, experiments: Sequence[str] = (), finished: bool = False
) -> AnalysisData:
    """Read the frames of ``experiments`` (all when empty) from an open store.

    An unknown experiment name or an experiment without a stored generation is a
    UsageError naming it. With ``finished`` only the repetitions whose run finished are
    read: a run still going, or one stopped part-way, would otherwise add its early
    generations to every per-generation figure. Genotypes are fetched later, only for
    the robots a figure draws, so the store must stay open while figures are made.
    """
    configs = store.experiment_configs()
    unknown = [name for name in experiments if name not in configs]
    if unknown:
        available = ", ".join(sorted(configs)) or "none"
        raise UsageError(
            f"no experiment named {', '.join(unknown)} in {store.label} (available: {available})"
        )
    names = list(experiments) or None
    population = store.population_frame(names)
    generations = store.generation_frame(names)
    stored = set(population["experiment"])
    empty = [name for name in (names or sorted(configs)) if name not in stored]
    if names and empty:
        raise UsageError(f"experiment {', '.join(empty)} has no stored generation in {store.label}")
    chosen = {k: v for k, v in configs.items() if names is None or k in names}
    robots = store.export_frame(names)
    if finished:
        keep = _finished_runs(store, sorted(set(population["experiment"])))
        population, generations, robots = (
            _only(frame, keep) for frame in (population, generations, robots)
        )
    return AnalysisData(
        population, generations, chosen, genotypes=_genotype_lookup(store), robots=robots
    )


def _finished_runs(store: Store, experiments: Sequence[str]) -> set[tuple[str, int]]:
    done = {
        (run.experiment, run.repetition)
        for run in store.runs_overview()
        if run.status == "finished" and run.repetition is not None
    }
    with_one = {name for name, _ in done}
    bare = [name for name in experiments if name not in with_one]
    if bare:
        raise UsageError(
            f"experiment {', '.join(bare)} has no finished repetition in {store.label} "
            "(leave out --finished to see the runs so far)"
        )
    return done


def _only(frame: pd.DataFrame, keep: set[tuple[str, int]]) -> pd.DataFrame:
    if frame.empty:
        return frame
    pairs = zip(frame["experiment"], frame["repetition"], strict=True)
    mask = [(name, int(rep)) in keep for name, rep in pairs]
    return frame[mask].reset_index(drop=True)


def record_lookup(store: Store) -> RecordLookup:
    """Stored robots by id (genotype, measures and config), for replaying them."""
    return store.robot


def _genotype_lookup(store: Store) -> GenotypeLookup:
    # The tables of one report count the same final robots' bodies: read each once.
    known: dict[str, str] = {}

    def lookup(robot_ids: Sequence[str]) -> Mapping[str, str]:
        for robot_id in robot_ids:
            if robot_id not in known:
                known[robot_id] = store.robot(robot_id).row.genotype_json
        return {robot_id: known[robot_id] for robot_id in robot_ids}

    return lookup
