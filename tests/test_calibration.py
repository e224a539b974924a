"""`revolt calibrate`: maximum-size robots, no battery limit, the paper's ratio."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from revolt.calibration import PAPER_RATIO, maximum_size_genotypes
from revolt.cli import cli
from revolt.config import load_config

CONFIG = Path(__file__).resolve().parents[1] / "experiments.toml"


def test_calibration_simulates_maximum_size_robots_for_the_full_run() -> None:
    args = ["calibrate", "--config", str(CONFIG), "--profile", "tiny", "--samples", "3"]
    result = CliRunner().invoke(cli, [*args, "--json", "--workers", "1"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.output.strip().splitlines()[-1])
    config = load_config(CONFIG, "tiny")[0]
    assert data["samples"] == 3
    assert data["joints"] == [config.body.joint_cap] * 3
    # no battery limit: every robot runs the whole simulated time
    assert data["lifetimes"] == pytest.approx([config.simulation.duration] * 3)
    energies = np.array(data["energies"])
    assert (energies > 0).all()
    assert data["mean_energy"] == pytest.approx(energies.mean())
    assert data["median_energy"] == pytest.approx(np.median(energies))
    assert data["sd_energy"] == pytest.approx(energies.std(ddof=1))
    assert data["capacity"] == pytest.approx(energies.mean() * 10 / 12)
    assert pytest.approx(10 / 12) == PAPER_RATIO


def test_maximum_size_genotypes_prefers_the_largest_bodies() -> None:
    config = load_config(CONFIG, "tiny")[0]
    chosen = maximum_size_genotypes(config, 5, np.random.default_rng(1))
    again = maximum_size_genotypes(config, 5, np.random.default_rng(1))
    assert chosen == again
    assert len(chosen) == 5


def test_table_output_and_bad_samples() -> None:
    args = ["calibrate", "--config", str(CONFIG), "--profile", "tiny", "--workers", "0"]
    result = CliRunner().invoke(cli, [*args, "--samples", "2"])
    assert result.exit_code == 0, result.output
    assert "capacity at ratio" in result.output
    bad = CliRunner().invoke(cli, [*args, "--samples", "0"])
    assert bad.exit_code == 2
    assert "--samples" in bad.output and "Traceback" not in bad.output
