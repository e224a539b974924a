"""``make bench`` kept working: scripts/bench.py end to end, every part, a few simulated
seconds each.

The benchmark checks itself as it goes (the fixed robots have the sizes the body limits
allow, the bare PyBullet loops reproduce revolt's paths), so a run that exits 0 and
prints its JSON is a benchmark that still measures what it says.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

#: Every part ``make bench`` runs, shortened: under a second of simulated time per robot.
SMOKE = [
    "--duration", "0.5", "--repeats", "1", "--pool-tasks", "4", "--pool-duration", "0.5",
    "--memory-evals", "10", "--set-robots", "2", "--set-duration", "0.5",
    "--reuse-profile", "tiny", "--reuse-profile-mujoco", "tiny",
]  # fmt: skip


@pytest.mark.slow
def test_bench_runs_every_default_part_and_prints_its_json(tmp_path: Path) -> None:
    # The peer part is run for real by tests/test_peer.py; here, with no index to install
    # from and an empty folder, it must skip itself in one line (and the suite stays short).
    env = {**os.environ, "TMPDIR": str(tmp_path), "PIP_NO_INDEX": "1", "PIP_FIND_LINKS": ""}
    peer_env = tmp_path / "peer-env"
    done = subprocess.run(
        [sys.executable, str(REPO / "scripts" / "bench.py"), *SMOKE, "--peer-env", str(peer_env)],
        capture_output=True, text=True, cwd=tmp_path, env=env, timeout=600,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert set(result["overhead_ratio_per_robot"]) == {"small", "snake", "largest"}
    assert all(ratio > 0.0 for ratio in result["overhead_ratio_per_robot"].values())
    assert result["robots"] == 2
    assert result["evolved_steps_per_s"] > 0
    assert 0.0 <= result["idle_share"] <= 1.0
    assert 0.0 <= result["cache_reuse_share"] <= 1.0
    assert result["pool_speedup"] > 0.0
    assert result["mujoco_cpu_s_per_eval"] > 0.0
    assert 0.0 <= result["cache_reuse_share_mujoco"] <= 1.0
    assert result["paper_protocol_core_hours"] > 0.0
    assert result["paper_protocol_core_hours_mujoco"] > 0.0
    # shortened evaluations: the figures say they are not the protocol's cost
    assert result["paper_protocol_evaluation_s"] == 0.5
    costs = [row for row in done.stderr.splitlines() if row.startswith("cost")]
    assert len(costs) == 2 and all("not its cost" in row for row in costs), costs
    # the settings studies on both engines, each variant's speed-up and rank correlations
    for study in ("settings_study", "mujoco_settings_study"):
        rows = result[study]
        assert rows and all(row["speed_up"] > 0.0 and row["robots_run"] == 2 for row in rows)
        assert all({"spearman_speed", "spearman_energy", "identical"} <= set(row) for row in rows)
    same = {row["setting"]: row["identical"] for row in result["mujoco_settings_study"]}
    assert same["8 periods in every block"] == 2  # revolt's blocks change no bit
    assert "peer" in result or "peer_skipped" in result
    assert result["startup_help_s"] > 0.0 and result["startup_version_cpu_s"] > 0.0
    parts = ("startup", "small", "snake", "largest", "pool", "memory", "evolved", "settings")
    parts += ("engines", "cost     MuJoCo")
    for line in (*parts, "peer"):
        assert any(row.startswith(line) for row in done.stderr.splitlines()), line


def test_bench_refuses_an_unknown_part() -> None:
    done = subprocess.run(
        [sys.executable, str(REPO / "scripts" / "bench.py"), "--parts", "overhead,nope"],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert done.returncode == 2
    assert "unknown parts ['nope']" in done.stderr
