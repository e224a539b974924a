"""Bad configs: each gives one ConfigError naming the offending key, and nothing is written."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from click.testing import CliRunner

from revolt.cli import cli
from revolt.config import load_config
from revolt.errors import ConfigError

GOOD = """\
[protocol]
seed = 3
repetitions = 2
[protocol.evolution]
mu = 8
lam = 8
[protocol.simulation]
duration = 5.0
[experiments.baseline]
formulation = "speed"
[experiments.battery]
formulation = "nsga2"
[profiles.tiny.evolution]
mu = 4
"""

# (id, text appended to GOOD or replacing a line, expected key, words of the problem)
CASES: list[tuple[str, str, str, str]] = [
    (
        "unknown-top-level",
        "[protcol]\nseed = 1\n",
        "protcol",
        "allowed: experiments, profiles, protocol",
    ),
    ("unknown-protocol-key", "seeds = 1", "protocol.seeds", "unknown key"),
    (
        "unknown-section-key",
        "[protocol.body]\nmax_joint = 3\n",
        "protocol.body.max_joint",
        "max_joints",
    ),
    (
        "unknown-experiment-key",
        "[experiments.other]\nformula = 'speed'\n",
        "experiments.other.formula",
        "formulation",
    ),
    (
        "unknown-experiment-section-key",
        "[experiments.battery.simulation]\ncapcity = 3.0\n",
        "experiments.battery.simulation.capcity",
        "capacity",
    ),
    (
        "unknown-profile-key",
        "[profiles.big.evolution]\nmuu = 4\n",
        "profiles.big.evolution.muu",
        "unknown key",
    ),
    (
        "wrong-type-string",
        "[protocol.genotype]\niterations = 'three'\n",
        "protocol.genotype.iterations",
        "an integer (got 'three')",
    ),
    (
        "wrong-type-float-for-int",
        "[protocol.body]\nmax_bricks = 2.5\n",
        "protocol.body.max_bricks",
        "an integer",
    ),
    (
        "bool-for-int",
        "[protocol.genotype]\niterations = true\n",
        "protocol.genotype.iterations",
        "got boolean true",
    ),
    (
        "bool-for-float",
        "[experiments.x]\nenergy_limit = false\n",
        "experiments.x.energy_limit",
        "a number",
    ),
    (
        "out-of-range-section",
        "[protocol.body]\nmax_joints = -1\n",
        "protocol.body.max_joints",
        "[0, 1000]",
    ),
    (
        "out-of-range-from-profile",
        "[profiles.tiny.simulation]\nduration = -2.0\n",
        "profiles.tiny.simulation.duration",
        "(0, 3600]",
    ),
    (
        "bad-choice-shortcut",
        "[experiments.fast]\nformulation = 'fastest'\n",
        "experiments.fast.formulation",
        "'nsga2'",
    ),
    (
        "bad-weights",
        "[experiments.w]\nweights = [1.0]\n",
        "experiments.w.weights",
        "an array of 2 values",
    ),
    (
        "bad-executor",
        "[protocol.executor]\nkind = 'slurm'\n",
        "protocol.executor.kind",
        "'pool', 'ray'",
    ),
    ("repetitions-zero", "[profiles.none]\nrepetitions = 0\n", "profiles.none.repetitions", ">= 1"),
    (
        "section-not-a-table",
        "[experiments.y]\nsimulation = 3\n",
        "experiments.y.simulation",
        "a table",
    ),
]


def _profile(case_id: str) -> str:
    return {"out-of-range-from-profile": "tiny", "repetitions-zero": "none"}.get(case_id, "paper")


def _write(tmp_path: Path, extra: str) -> Path:
    path = tmp_path / "experiments.toml"
    # "seeds" goes inside [protocol] itself; everything else is a table of its own.
    text = GOOD.replace("seed = 3", extra) if extra.startswith("seeds") else GOOD + extra
    path.write_text(text, encoding="utf-8")
    return path


@pytest.mark.parametrize(("case_id", "extra", "key", "problem"), CASES, ids=[c[0] for c in CASES])
def test_bad_value_names_its_key(
    tmp_path: Path, case_id: str, extra: str, key: str, problem: str
) -> None:
    path = _write(tmp_path, extra)
    with pytest.raises(ConfigError) as caught:
        load_config(path, _profile(case_id))
    assert caught.value.key == key
    assert problem in caught.value.problem
    assert "\n" not in str(caught.value)


def test_cross_field_range_error_names_where_the_value_was_written(tmp_path: Path) -> None:
    # Distinct tournaments cannot draw more candidates than mu: the profile's mu = 4 is
    # fine, an experiment's k = 6 is not.
    text = '[experiments.battery.evolution]\ntournament_k = 6\ntournament = "distinct"\n'
    path = _write(tmp_path, text)
    with pytest.raises(ConfigError) as caught:
        load_config(path, "tiny")
    assert caught.value.key == "experiments.battery.evolution.tournament_k"


@pytest.mark.parametrize(
    ("kwargs", "key", "problem"),
    [
        ({"profile": "huge"}, "profile", "unknown profile 'huge'; allowed: paper, tiny"),
        (
            {"experiments": ["batery"]},
            "experiment",
            "unknown experiment 'batery'; allowed: baseline, battery",
        ),
        ({"overrides": {"executor": {"workers": -1}}}, "overrides.executor.workers", ">= 0"),
        ({"overrides": {"seed": "x"}}, "overrides.seed", "an integer"),
    ],
    ids=["unknown-profile", "unknown-experiment", "bad-override", "override-type"],
)
def test_bad_selection_lists_what_is_allowed(
    tmp_path: Path, kwargs: dict[str, Any], key: str, problem: str
) -> None:
    path = _write(tmp_path, "")
    with pytest.raises(ConfigError) as caught:
        load_config(path, **kwargs)
    assert caught.value.key == key
    assert problem in caught.value.problem


def test_toml_syntax_error_gives_file_and_line(tmp_path: Path) -> None:
    path = tmp_path / "broken.toml"
    path.write_text("[protocol]\nseed = 1\nmu = = 4\n", encoding="utf-8")
    with pytest.raises(ConfigError) as caught:
        load_config(path)
    assert caught.value.key == str(path)
    assert "invalid TOML" in caught.value.problem and "line 3" in caught.value.problem


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError) as caught:
        load_config(tmp_path / "nope.toml")
    assert str(caught.value) == f"{tmp_path / 'nope.toml'}: no such config file"


def test_a_file_without_experiments(tmp_path: Path) -> None:
    path = tmp_path / "empty.toml"
    path.write_text("[protocol]\nseed = 1\n", encoding="utf-8")
    with pytest.raises(ConfigError) as caught:
        load_config(path)
    assert caught.value.key == "experiments"


@pytest.mark.parametrize(
    ("extra", "key"),
    [
        ("[protocol.evolution]\nmu = true\n", "protocol.evolution.mu"),
        (
            "[experiments.battery.simulation]\npower = 'negative'\n",
            "experiments.battery.simulation.power",
        ),
    ],
)
def test_evolve_exits_2_with_one_line_and_writes_nothing(
    tmp_path: Path, extra: str, key: str
) -> None:
    # TOML forbids redefining a table, so these go into a file of their own.
    text = GOOD.replace("[protocol.evolution]\nmu = 8\nlam = 8\n", "") + extra
    path = tmp_path / "experiments.toml"
    path.write_text(text, encoding="utf-8")
    db = tmp_path / "results.db"
    result = CliRunner().invoke(cli, ["evolve", "--config", str(path), "--db", str(db)])
    assert result.exit_code == 2
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"Error: {key}: ")
    assert "Traceback" not in result.output
    assert not db.exists()


def test_an_unselected_experiment_is_checked_too(tmp_path: Path) -> None:
    path = _write(tmp_path, "[experiments.battery.simulation]\ntimestep = 1.0\n")
    with pytest.raises(ConfigError) as caught:
        load_config(path, experiments=["baseline"])
    assert caught.value.key == "experiments.battery.simulation.timestep"
