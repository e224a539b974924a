"""The experiment's rewriting depth reaches evaluation, storage and replay alike."""

from __future__ import annotations

from pathlib import Path

from click.testing import CliRunner

from revolt.body import develop
from revolt.cli import cli
from revolt.config import ExperimentConfig
from revolt.genotype import from_json
from revolt.replay import rebuild, replay
from revolt.store import open_store

CONFIG = Path(__file__).resolve().parents[1] / "experiments.toml"


def test_two_iterations_are_used_by_evolve_and_replay(tmp_path: Path) -> None:
    text = CONFIG.read_text().replace("iterations = 3", "iterations = 2", 1)
    config = tmp_path / "experiments.toml"
    config.write_text(text)
    db = tmp_path / "r.db"
    args = ["evolve", "--config", str(config), "--profile", "tiny", "--db", str(db)]
    result = CliRunner().invoke(cli, [*args, "--quiet", "--experiment", "baseline"])
    assert result.exit_code == 0, result.output
    with open_store(db, create=False) as store:
        rows = store.export_frame()
        differs = 0
        for robot_id, joints in zip(rows["robot_id"], rows["joints"], strict=True):
            record = store.robot(robot_id)
            genotype = from_json(record.row.genotype_json)
            limits = ExperimentConfig.from_dict(record.config).body
            two = develop(genotype, limits, 2).body
            three = develop(genotype, limits, 3).body
            # the stored descriptors are those of the two-iteration body
            assert two.joints == joints
            assert rebuild(record).body == two
            differs += two != three
        assert differs > 0, "no robot shows the difference; the test would prove nothing"
        assert replay(store.robot(rows["robot_id"][0])).matched
