"""`revolt regress`: rerun a tiny fixed-seed experiment and compare it with a golden file."""

from __future__ import annotations

import math
import sys
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import click
from rich.console import Console
from rich.table import Table

from revolt.cli.options import force_option, json_option, outputs_for, print_json, workers_option
from revolt.cli.parsing import flags_for
from revolt.config import DEFAULT_PROFILE
from revolt.errors import UsageError
from revolt.regress import (
    DEFAULT_TOLERANCE,
    Comparison,
    Drift,
    GoldenMismatch,
    check_configs,
    check_tolerance,
    compare,
    load_golden,
    run_summaries,
    save_golden,
)

__all__ = ["comparison_record", "drift_lines", "regress", "render_drifts"]

_HEADERS = ("experiment", "rep", "gen", "measure", "golden", "current", "rel. diff")


@click.command()
@click.option(
    "--config",
    "config_path",
    type=click.Path(path_type=Path),
    required=True,
    help="Experiments file of the regression run (small, fixed seed).",
)
@click.option(
    "--golden",
    "golden_path",
    type=click.Path(path_type=Path),
    required=True,
    help="Golden file (JSON) to compare with, or to write with --update.",
)
@click.option("--update", is_flag=True, help="Rewrite the golden file from this run.")
@click.option(
    "--tolerance",
    type=float,
    default=DEFAULT_TOLERANCE,
    show_default=True,
    help="Relative tolerance when the platform differs from the golden file's.",
)
@click.option("--profile", default=DEFAULT_PROFILE, show_default=True, help="Config profile.")
@workers_option
@force_option
@json_option
def regress(
    config_path: Path,
    golden_path: Path,
    update: bool,
    tolerance: float,
    profile: str,
    workers: int | None,
    force: bool,
    as_json: bool,
) -> None:
    """Run a small fixed-seed evolution and compare it with a golden file.

    Per experiment and generation it compares the hypervolume, the number of valid
    members and the min, quartiles and max of speed and remaining charge. On the platform
    the golden file was recorded on (machine, OS, Python, numpy, PyBullet) the values must
    be identical; elsewhere within --tolerance. Drift prints a table (a JSON document with
    --json) and exits with 1.

    \b
    Example: revolt regress --config tests/golden/regress.toml --golden tests/golden/regress.json
    Example: revolt regress --config tests/golden/regress.toml --golden new.json --update
    """
    with flags_for({"tolerance": "--tolerance"}), _update_hint():
        check_tolerance(tolerance)
        outputs = outputs_for(None, force)
        if update:
            outputs.check(golden_path, "json")  # before the run, not after it
        golden = None if update else load_golden(golden_path)
        if golden is not None:
            check_configs(golden, config_path, profile)
    current = run_summaries(config_path, profile, workers)
    if golden is None:
        save_golden(golden_path, current, outputs)
        click.echo(f"wrote {golden_path}: {len(current.summaries)} generations")
        return
    comparison = compare(golden, current, tolerance)
    if as_json:
        print_json(comparison_record(comparison))
        sys.exit(1 if comparison.drifted else 0)
    click.echo(_headline(comparison))
    if comparison.drifted:
        console = Console(highlight=False)
        if console.is_terminal:
            render_drifts(comparison.drifts, console)
        else:
            for line in drift_lines(comparison.drifts):
                click.echo(line)
        sys.exit(1)


def _headline(comparison: Comparison) -> str:
    if comparison.exact:
        how = "exactly (same platform as the golden file)"
    else:
        platform = "; ".join(comparison.platform_differences)
        how = f"within relative tolerance {comparison.tolerance:g} (platform: {platform})"
    outcome = f"{len(comparison.drifts)} drifted" if comparison.drifted else "no drift"
    return f"compared {comparison.compared} values {how}: {outcome}"


def comparison_record(comparison: Comparison) -> dict[str, Any]:
    """The comparison as plain data, for ``--json`` (a missing value is null)."""
    drifts = []
    for drift in comparison.drifts:
        experiment, repetition, generation = drift.key
        relative = drift.relative
        drifts.append(
            {
                "experiment": experiment,
                "repetition": repetition,
                "generation": generation,
                "measure": drift.measure,
                "golden": drift.golden,
                "current": drift.current,
                "relative": relative if math.isfinite(relative) else None,
            }
        )
    return {
        "compared": comparison.compared,
        "exact": comparison.exact,
        "tolerance": comparison.tolerance,
        "platform_differences": comparison.platform_differences,
        "drifted": comparison.drifted,
        "drifts": drifts,
    }


def render_drifts(drifts: Sequence[Drift], console: Console) -> None:
    """Print the drifted values as a Rich table."""
    table = Table(*_HEADERS, title="drift from the golden file")
    for drift in drifts:
        table.add_row(*_cells(drift))
    console.print(table)


def drift_lines(drifts: Sequence[Drift]) -> list[str]:
    """The drifted values as tab-separated lines (a header first), for logs and pipes."""
    return ["\t".join(_HEADERS)] + ["\t".join(_cells(drift)) for drift in drifts]


def _cells(drift: Drift) -> list[str]:
    experiment, repetition, generation = drift.key
    return [
        experiment,
        str(repetition),
        str(generation),
        drift.measure,
        _value(drift.golden),
        _value(drift.current),
        f"{drift.relative:.3g}",
    ]


def _value(value: float | None) -> str:
    # repr: the shortest text that reads back as the same float, so exact drift shows.
    return "-" if value is None else repr(value)


@contextmanager
def _update_hint() -> Iterator[None]:
    """A missing or outdated golden file is recorded (again) with --update."""
    try:
        yield
    except GoldenMismatch as exc:
        raise UsageError(f"{exc}; record it with --update") from None
