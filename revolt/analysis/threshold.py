"""The speed threshold of Table 1 and the size-speed figure: in cm/s, as a quantile of the
pooled final speeds, or as the paper's 7 cm/s scaled to this database.

The paper's 7 cm/s sits at 1.77 times its battery experiment's median speed (3.95 cm/s);
robots of a shorter or smaller run rarely come near 7 cm/s, so a fixed line can leave
Table 1 empty. ``--threshold`` takes ``7`` (cm/s), ``q0.9`` (the 0.9 quantile of the
final-generation speeds of every experiment compared, valid robots only), ``paper`` (7 cm/s
times this database's battery median over the paper's) or ``paper:F`` (F times that).

The threshold is in the task's unit: for ``target`` experiments (whose first objective is
the distance gained toward the target) a number is the distance left, in cm, and a robot
passes when it ends closer than that; the tables say so. Comparisons still run on the
first objective: ``value`` is the threshold there (the start's distance to the target
less the distance left), ``start`` the distance it is counted from.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from revolt.analysis.data import AnalysisData, battery_experiment, final_generation
from revolt.errors import UsageError
from revolt.measures import task_measure, valid_mask
from revolt.sim.tasks import TaskSettings

PAPER_THRESHOLD = 7.0  # cm/s, the paper's "acceptable speed"
PAPER_BATTERY_MEDIAN = 3.95  # cm/s, the paper's battery-experiment median speed


@dataclass(frozen=True)
class Threshold:
    """A resolved threshold: ``value`` on the first objective and, unless given as a
    number, its ``basis``. ``start`` (cm): for ``target`` experiments, the distance the
    distance left is counted from (the threshold reads ``start - value`` cm left);
    ``unit``: the first objective's otherwise."""

    value: float
    basis: str | None = None
    start: float | None = None
    unit: str = "cm/s"


def objective_text(
    value: float, start: float | None = None, unit: str = "cm/s", digits: int = 4
) -> str:
    """A value of the first objective as its task states it: ``7 cm/s``, or for the
    ``target`` task (``start`` given) ``20 cm left to the target``."""
    if start is None:
        return f"{value:.{digits}g} {unit}"
    return f"{start - value:.{digits}g} cm left to the target"


def passing_text(value: float, start: float | None = None, unit: str = "cm/s") -> str:
    """What a robot past the threshold does: ``faster than 7 cm/s``, ``ending with less
    than 20 cm left to the target``."""
    if start is not None:
        return f"ending with less than {objective_text(value, start)}"
    return f"{'faster than' if unit == 'cm/s' else 'above'} {objective_text(value, unit=unit)}"


def parse_threshold(text: str) -> tuple[str, float]:
    """``(kind, number)`` of a ``--threshold`` text: ``cm/s``, ``quantile`` or ``paper``."""
    spec = text.strip().lower()
    try:
        if spec.startswith("q"):
            kind, number = "quantile", float(spec[1:])
            if not 0.0 <= number <= 1.0:
                raise ValueError
        elif spec == "paper" or spec.startswith("paper:"):
            kind, number = "paper", float(spec[6:] or 1.0)
            if number <= 0:
                raise ValueError
        else:
            kind, number = "cm/s", float(spec)
    except ValueError:
        raise UsageError(
            "--threshold takes a speed in cm/s (7), a quantile of the pooled final speeds "
            f"(q0.9) or a multiple of the paper's threshold scaled here (paper, paper:1.5); "
            f"got {text!r}"
        ) from None
    if not math.isfinite(number):
        raise UsageError(f"--threshold must be finite (got {text!r})")
    return kind, number


def resolve_threshold(
    text: str, data: AnalysisData, generation: int | None = None, battery: str | None = None
) -> Threshold:
    """The threshold ``text`` means on ``data`` (its final, or the given, generation)."""
    kind, number = parse_threshold(text)
    start, unit = _scale(data)
    if kind == "cm/s":
        if start is None:
            return Threshold(number, unit=unit)
        if number < 0.0:
            raise UsageError(f"--threshold {text}: a distance left to the target is 0 cm or more")
        return Threshold(start - number, start=start)
    final = final_generation(data, generation)
    final = final[valid_mask(final)]
    if final.empty:
        raise UsageError(f"--threshold {text}: no valid final-generation robot to scale it by")
    if kind == "quantile":
        value = float(final["speed"].astype(float).quantile(number))
        what = "speeds" if unit == "cm/s" else "first objectives"
        if start is not None:
            what = "distances gained toward the target"
        basis = f"the {number:g} quantile of the pooled final-generation {what}"
        return Threshold(value, basis, start, unit)
    if start is not None or unit != "cm/s":
        raise UsageError(
            f"--threshold {text} scales the paper's speed, and these experiments' first "
            f"objective is not a speed ({unit if start is None else 'cm left to the target'})"
        )
    name = battery_experiment(data, battery)
    if name is None:
        raise UsageError(
            f"--threshold {text} scales by the battery experiment's median speed, and there "
            "is no NSGA-II experiment here (name one with --battery-experiment)"
        )
    median = float(final.loc[final["experiment"] == name, "speed"].astype(float).median())
    if math.isnan(median):
        raise UsageError(f"--threshold {text}: experiment {name} has no valid final robot")
    value = number * PAPER_THRESHOLD * median / PAPER_BATTERY_MEDIAN
    times = "" if number == 1.0 else f"{number:g} x "
    return Threshold(
        value,
        f"{times}the paper's {PAPER_THRESHOLD:g} cm/s scaled by {name}'s final median speed, "
        f"{median:.3g} cm/s, against the paper's {PAPER_BATTERY_MEDIAN:g}",
    )


def _scale(data: AnalysisData) -> tuple[float | None, str]:
    """How a threshold on these experiments reads: the target's start distance (cm) when
    every experiment is a ``target`` one at the same distance, else the first objective's
    unit (``cm/s``; ``cm gained`` for targets at different distances; ``task units`` for
    tasks measured in different units)."""
    configs = [data.configs.get(name) for name in data.experiments]
    tasks = [TaskSettings() if config is None else config.task for config in configs]
    kinds = {task.kind for task in tasks}
    if kinds != {"target"}:
        units = {task_measure(kind).objective_unit for kind in kinds} or {"cm/s"}
        return None, units.pop() if len(units) == 1 else "task units"
    starts = {100.0 * math.hypot(*task.target) for task in tasks}
    if len(starts) > 1:
        return None, "cm gained toward the target"
    return starts.pop(), "cm"
