"""The speed threshold of Table 1 and the size-speed figure: in cm/s, as a quantile of the
pooled final speeds, or as the paper's 7 cm/s scaled to this database.

The paper's 7 cm/s sits at 1.77 times its battery experiment's median speed (3.95 cm/s);
robots of a shorter or smaller run rarely come near 7 cm/s, so a fixed line can leave
Table 1 empty. ``--threshold`` takes ``7`` (cm/s), ``q0.9`` (the 0.9 quantile of the
final-generation speeds of every experiment compared, valid robots only), ``paper`` (7 cm/s
times this database's battery median over the paper's) or ``paper:F`` (F times that).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from revolt.analysis.data import AnalysisData, battery_experiment, final_generation
from revolt.errors import UsageError
from revolt.measures import valid_mask

PAPER_THRESHOLD = 7.0  # cm/s, the paper's "acceptable speed"
PAPER_BATTERY_MEDIAN = 3.95  # cm/s, the paper's battery-experiment median speed


@dataclass(frozen=True)
class Threshold:
    """A resolved threshold: ``value`` in cm/s and, unless given in cm/s, its ``basis``."""

    value: float
    basis: str | None = None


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
    if kind == "cm/s":
        return Threshold(number)
    final = final_generation(data, generation)
    final = final[valid_mask(final)]
    if final.empty:
        raise UsageError(f"--threshold {text}: no valid final-generation robot to scale it by")
    if kind == "quantile":
        value = float(final["speed"].astype(float).quantile(number))
        return Threshold(value, f"the {number:g} quantile of the pooled final-generation speeds")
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
