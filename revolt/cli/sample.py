"""`revolt sample`: develop (and optionally simulate) one random robot."""

from __future__ import annotations

import click


@click.command()
@click.option("--seed", type=int, required=True, help="Seed of the random genotype.")
def sample(seed: int) -> None:
    """Develop a random robot and print its descriptors.

    Example: revolt sample --seed 3 --json
    """
    raise click.ClickException("not available yet")
