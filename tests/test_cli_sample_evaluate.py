"""`revolt sample --evaluate`: the sampled robot simulated through the real CLI."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from click.testing import CliRunner

from revolt.body import BodySettings, develop
from revolt.cli import cli
from revolt.cli.sample import sample_genotype
from revolt.config import load_config
from revolt.executors import EvalTask
from revolt.genotype import GenotypeSettings, to_json
from revolt.sim import Measures, SimSettings, simulate


def run(*args: str) -> tuple[int, str]:
    result = CliRunner().invoke(cli, ["sample", *args])
    return result.exit_code, result.output


def test_json_measures_match_the_library() -> None:
    code, output = run("--seed", "3", "--evaluate", "--duration", "2", "--json")
    assert code == 0, output
    report = json.loads(output)
    for key in ("speed", "remaining_charge", "energy", "balance", "lifetime", "joints"):
        assert key in report
    task = EvalTask(
        to_json(sample_genotype(3)), GenotypeSettings(), BodySettings(), SimSettings(duration=2.0)
    )
    expected = simulate(task.job(task.develop()))
    fields = {k: v for k, v in report.items() if k in Measures.__dataclass_fields__}
    assert Measures.from_dict(fields) == expected
    assert report["joints"] == develop(sample_genotype(3), BodySettings(), 3).body.joints
    assert report["lifetime"] == 2.0
    assert report["energy"] + report["remaining_charge"] == pytest.approx(SimSettings().capacity)


def test_table_shows_the_measures() -> None:
    code, output = run("--seed", "3", "--evaluate", "--duration", "1")
    assert code == 0, output
    for name in ("speed", "remaining_charge", "balance", "lifetime", "joints"):
        assert name in output


def test_without_evaluate_there_are_no_measures() -> None:
    code, output = run("--seed", "3", "--json")
    assert code == 0, output
    assert "speed" not in json.loads(output)


def test_bad_durations_are_one_line_usage_errors() -> None:
    code, output = run("--seed", "3", "--evaluate", "--duration", "-1")
    assert code == 2
    assert output.strip() == "Error: --duration: must be a number in (0, 3600] s (got -1.0)"
    code, output = run("--seed", "3", "--duration", "5")
    assert code == 2
    assert output.strip() == "Error: --duration only applies with --evaluate"


def test_settings_can_come_from_an_experiment_of_the_config() -> None:
    config_path = Path(__file__).resolve().parents[1] / "experiments.toml"
    args = ["--seed", "5", "--evaluate", "--json", "--config", str(config_path)]
    code, output = run(*args, "--profile", "tiny", "--experiment", "battery")
    assert code == 0, output
    report = json.loads(output)
    config = load_config(config_path, "tiny", ["battery"])[0]
    genotype = sample_genotype(5, config.genotype)
    task = EvalTask.of(config, to_json(genotype))
    robot = task.develop()
    expected = simulate(task.job(robot))
    # tiny: 2 s runs, at most 4 joints, the calibrated capacity
    assert report["lifetime"] == expected.lifetime <= 2.0
    assert report["joints"] == robot.body.joints <= 4
    assert report["energy"] + report["remaining_charge"] == pytest.approx(3.47)
    assert report["speed"] == expected.speed
    code, output = run("--seed", "5", "--config", "missing.toml")
    assert code == 2 and "missing.toml" in output
