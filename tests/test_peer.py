"""The bench's peer part (scripts/peer.py, scripts/peer_revolve2.py): revolt's evolved
bodies described for Revolve2, the part skipped in one line when Revolve2 cannot be
installed, and, where the Revolve2 environment exists, the three evaluators timed."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from types import ModuleType

import pytest

from revolt.body import robogen
from revolt.body.modules import HINGE, SENSOR
from revolt.config import load_config
from revolt.executors import EvalTask

REPO = Path(__file__).resolve().parents[1]
BENCH = [sys.executable, str(REPO / "scripts" / "bench.py"), "--parts", "peer"]


def _scripts(name: str) -> ModuleType:
    sys.path.insert(0, str(REPO / "scripts"))
    try:
        return __import__(name)
    finally:
        sys.path.remove(str(REPO / "scripts"))


def _evolved(count: int) -> list[dict[str, str]]:
    lines = (REPO / "scripts" / "evolved.jsonl").read_text(encoding="utf-8").splitlines()[1:]
    rows = [json.loads(line) for line in lines if line.strip()]
    return [row for row in rows if row["source"] != "random"][:count]


def test_describe_gives_the_body_tree_hinges_and_brain_of_evolved_robots() -> None:
    peer = _scripts("peer")
    config = load_config(REPO / "experiments.toml", "paper")[0]
    for row in _evolved(6):
        robot = EvalTask.of(config, row["genotype"]).develop()
        described = peer.describe(robot)
        modules = described["modules"]
        assert [m["index"] for m in modules] == [
            m.index for m in robot.body.modules if m.kind != SENSOR
        ]
        seen = set()
        for m in modules:  # every parent comes before its children, sensors left out
            assert m["parent"] is None or m["parent"] in seen
            seen.add(m["index"])
        assert described["hinges"] == [m.index for m in robot.body.modules if m.kind == HINGE]
        assert described["oscillators"] == [
            (o.period, o.phase, o.amplitude) for o in robot.brain.oscillators
        ]
        turning = [link for link in robogen.links(robot.body) if link.joint is not None]
        assert [a["axis"] for a in described["axes"]] == [link.axis for link in turning]
        assert len(described["axes"]) == robot.body.joints > 0


def test_peer_part_says_in_one_line_that_revolve2_could_not_be_installed(tmp_path: Path) -> None:
    env = {**os.environ, "PIP_NO_INDEX": "1", "PIP_FIND_LINKS": "", "TMPDIR": str(tmp_path)}
    done = subprocess.run(
        [*BENCH, "--peer-env", str(tmp_path / "peer-env"), "--set-robots", "1"],
        capture_output=True, text=True, env=env, timeout=300,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    skipped = [line for line in done.stderr.splitlines() if line.startswith("peer     skipped")]
    assert len(skipped) == 1 and "could not install Revolve2 1.2.4" in skipped[0]
    assert "Traceback" not in done.stderr
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert "could not install" in result["peer_skipped"]


@pytest.mark.slow
def test_peer_part_times_revolt_on_both_engines_and_revolve2(tmp_path: Path) -> None:
    peer = _scripts("peer")
    if not (peer.default_env() / f".revolt-peer-{peer.PEER_VERSION}").is_file():
        pytest.skip(f"no Revolve2 environment at {peer.default_env()} (bench.py --parts peer)")
    done = subprocess.run(
        [*BENCH, "--set-robots", "3", "--duration", "0.5", "--repeats", "1"],
        capture_output=True, text=True, env={**os.environ, "TMPDIR": str(tmp_path)}, timeout=300,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert result["peer_version"] == "1.2.4"
    every = result["peer"]["all"]
    assert 1 <= every["robots"] <= 3
    assert all(cpu > 0.0 for cpu in every["cpu_s_per_eval"].values())
    assert every["mujoco_vs_revolve2"] > 0.0 and every["pybullet_vs_revolve2"] > 0.0
    assert any(line.startswith("peer     all") for line in done.stderr.splitlines())
