"""`revolt calibrate`: the paper's procedure for the battery's initial charge."""

from __future__ import annotations

import json
from pathlib import Path

import click
from rich.console import Console
from rich.table import Table

from revolt.calibration import PAPER_RATIO, calibrate
from revolt.cli.options import (
    config_options,
    json_option,
    warn_if_oversubscribed,
    workers_option,
)
from revolt.cli.parsing import flags_for
from revolt.config import load_config
from revolt.executors import open_executor
from revolt.sim import ENGINES


@click.command()
@config_options
@click.option("--experiment", default=None, help="Experiment whose settings to use.")
@click.option("--samples", type=int, default=20, show_default=True, help="Robots to simulate.")
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of the robots.")
@click.option(
    "--engine",
    type=click.Choice(ENGINES),
    default=None,
    help="Physics engine to calibrate (default: the config's simulation.engine).",
)
@workers_option
@json_option
def calibrate_command(
    config_path: Path,
    profile: str,
    experiment: str | None,
    samples: int,
    seed: int,
    engine: str | None,
    workers: int | None,
    as_json: bool,
) -> None:
    """Measure the energy maximum-size robots use in a full run without a battery limit.

    Prints the mean, median and SD of the energy used, and the capacity at the paper's
    ratio (10 J for a mean use of 12 J). Each engine needs its own capacity: the same
    robots do different work in PyBullet and in MuJoCo.

    Example: revolt calibrate --config experiments.toml --samples 20 --engine mujoco
    """
    overrides: dict[str, object] = {}
    if workers is not None:
        overrides["executor.workers"] = workers
    if engine is not None:
        overrides["simulation.engine"] = engine
    selected = [experiment] if experiment else None
    config = load_config(config_path, profile, selected, overrides)[0]
    warn_if_oversubscribed(config.executor)
    flags = {"samples": "--samples", "seed": "--seed"}
    with flags_for(flags), open_executor(config.executor) as executor:
        result = calibrate(config, samples, seed, executor)
    if as_json:
        click.echo(json.dumps(result.to_dict()))
        return
    table = Table(title=f"Battery calibration ({config.name}, profile {profile}, {result.engine})")
    table.add_column("measure")
    table.add_column("value", justify="right")
    rows = [
        ("robots simulated", f"{len(result.energies)} (+{result.invalid} invalid)"),
        ("joints per robot", f"{min(result.joints)}-{max(result.joints)}"),
        ("bricks per robot", f"{min(result.bricks)}-{max(result.bricks)}"),
        ("simulated time", f"{result.duration:g} s"),
        ("mean energy used", f"{result.mean:.4f} J"),
        ("median energy used", f"{result.median:.4f} J"),
        ("SD of energy used", f"{result.sd:.4f} J"),
        (f"capacity at ratio {PAPER_RATIO:.4f}", f"{result.capacity:.4f} J"),
    ]
    for name, value in rows:
        table.add_row(name, value)
    Console().print(table)
