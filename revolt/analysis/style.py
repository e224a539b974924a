"""What the figures share in looks: one colour per experiment, the same in every figure."""

from __future__ import annotations

from collections.abc import Sequence

PALETTE = ("tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:pink")


def colours(names: Sequence[str]) -> dict[str, str]:
    """A colour per experiment name; the same sorted names get the same colours everywhere."""
    return {name: PALETTE[i % len(PALETTE)] for i, name in enumerate(names)}
