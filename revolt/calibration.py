"""Battery calibration: the paper's procedure for choosing the initial charge.

The paper ran robots of maximum size for a full lifetime without a battery limit, saw a mean
use of about 12 J, and set the capacity to 10 J so that evolution feels the limit. The
absolute figure depends on the simulator and the servo model, so revolt repeats the
procedure in the experiment's engine (each engine gets its own capacity): sample random
genotypes until ``samples`` of them develop to the joint limit, simulate each with an
effectively unlimited battery, and scale the mean energy used by the same ratio (10 / 12).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from revolt.config import ExperimentConfig
from revolt.errors import ConfigError, RevoltError
from revolt.executors import EvalTask, Executor, evaluate_tasks
from revolt.genotype import Genotype, random_genotype, to_json
from revolt.measures import is_valid
from revolt.sim.job import refused

PAPER_RATIO = 10.0 / 12.0  # the paper's capacity over the mean use of a maximum-size robot
UNLIMITED = 1e6  # J: far more than any robot can use in a run, so no run ends early


@dataclass(frozen=True)
class Calibration:
    """Energy used by maximum-size robots over a full run, and the capacity it suggests."""

    energies: tuple[float, ...]
    joints: tuple[int, ...]
    bricks: tuple[int, ...]
    lifetimes: tuple[float, ...]
    duration: float
    seed: int
    invalid: int
    engine: str = "pybullet"

    @property
    def mean(self) -> float:
        return float(np.mean(self.energies))

    @property
    def median(self) -> float:
        return float(np.median(self.energies))

    @property
    def sd(self) -> float:
        return float(np.std(self.energies, ddof=1)) if len(self.energies) > 1 else 0.0

    @property
    def capacity(self) -> float:
        """The initial charge at the paper's ratio of capacity to mean use."""
        return self.mean * PAPER_RATIO

    def to_dict(self) -> dict[str, object]:
        return {
            "engine": self.engine,
            "samples": len(self.energies),
            "invalid": self.invalid,
            "duration": self.duration,
            "seed": self.seed,
            "mean_energy": self.mean,
            "median_energy": self.median,
            "sd_energy": self.sd,
            "ratio": PAPER_RATIO,
            "capacity": self.capacity,
            "energies": list(self.energies),
            "joints": list(self.joints),
            "bricks": list(self.bricks),
            "lifetimes": list(self.lifetimes),
        }


def maximum_size_genotypes(
    config: ExperimentConfig, samples: int, rng: np.random.Generator, max_draws: int = 200_000
) -> list[Genotype]:
    """``samples`` random genotypes whose bodies reach the joint limit.

    The limit is the most joints a body can have as the experiment counts them
    (``body.joint_cap``: 9 for the paper's 10 under the original's counting). Among those
    bodies, the ones with the most bricks are preferred: draws continue until enough
    bodies with the joint limit are found, and then the largest are kept. With
    self-collision on, bodies whose parts overlap at birth are skipped: they are never
    simulated, so they use no energy.
    """
    if samples < 1:
        raise ConfigError("samples", f"at least 1 (got {samples})")
    found: list[tuple[int, int, Genotype]] = []
    wanted = config.body.joint_cap
    for draw in range(max_draws):
        genotype = random_genotype(rng, config.genotype)
        task = EvalTask.of(config, to_json(genotype))
        robot = task.develop()
        body = robot.body
        if body.joints == wanted and refused(task.job(robot)) is None:
            found.append((body.bricks, draw, genotype))
        if len(found) >= 4 * samples:
            break
    if len(found) < samples:
        raise RevoltError(
            f"only {len(found)} of {max_draws} random genotypes reached {wanted} joints"
        )
    found.sort(key=lambda item: (-item[0], item[1]))
    return [genotype for _, _, genotype in found[:samples]]


def calibrate(config: ExperimentConfig, samples: int, seed: int, executor: Executor) -> Calibration:
    """Simulate ``samples`` maximum-size robots without a battery limit and summarise."""
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ConfigError("seed", f"an integer >= 0 (got {seed!r})")
    genotypes = maximum_size_genotypes(config, samples, np.random.default_rng(seed))
    unlimited = dataclasses.replace(
        config, simulation=dataclasses.replace(config.simulation, capacity=UNLIMITED)
    )
    tasks = [EvalTask.of(unlimited, to_json(g)) for g in genotypes]
    outcomes = evaluate_tasks(tasks, executor)
    valid = [o for o in outcomes if is_valid(o)]
    if not valid:
        raise RevoltError("every calibration run failed; see the simulation settings")
    return Calibration(
        energies=tuple(o.energy for o in valid),
        joints=tuple(int(o.body.get("joints", 0)) for o in valid),
        bricks=tuple(int(o.body.get("bricks", 0)) for o in valid),
        lifetimes=tuple(o.measures.lifetime for o in valid),
        duration=config.simulation.duration,
        seed=seed,
        invalid=len(outcomes) - len(valid),
        engine=config.simulation.engine,
    )
