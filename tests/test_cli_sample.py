"""`revolt sample` through the real CLI group."""

from __future__ import annotations

import json
from pathlib import Path

import pybullet as pb
from click.testing import CliRunner
from PIL import Image

from revolt.body import DESCRIPTOR_NAMES, BodySettings, develop
from revolt.cli import cli
from revolt.cli.sample import sample_genotype
from revolt.genotype import from_json

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def test_prints_a_descriptor_table() -> None:
    result = CliRunner().invoke(cli, ["sample", "--seed", "3"])
    assert result.exit_code == 0, result.output
    assert "seed 3" in result.output
    for name in ("joints", "bricks", "symmetry", "length_of_limbs"):
        assert name in result.output


def test_json_has_descriptors_and_the_genotype() -> None:
    result = CliRunner().invoke(cli, ["sample", "--seed", "5", "--json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.output)
    assert set(DESCRIPTOR_NAMES) <= set(report)
    genotype = from_json(json.dumps(report["genotype"]))
    assert genotype == sample_genotype(5)
    body = develop(genotype, BodySettings(), 3).body
    assert (report["joints"], report["bricks"]) == (body.joints, body.bricks)


def test_same_seed_same_output_other_seed_other_genotype() -> None:
    runner = CliRunner()
    first = runner.invoke(cli, ["sample", "--seed", "8", "--json"]).output
    assert first == runner.invoke(cli, ["sample", "--seed", "8", "--json"]).output
    other = runner.invoke(cli, ["sample", "--seed", "9", "--json"]).output
    assert json.loads(first)["genotype"] != json.loads(other)["genotype"]


def test_writes_urdf_and_png(tmp_path: Path) -> None:
    urdf, png = tmp_path / "robot.urdf", tmp_path / "robot.png"
    result = CliRunner().invoke(
        cli, ["sample", "--seed", "3", "--urdf", str(urdf), "--png", str(png)]
    )
    assert result.exit_code == 0, result.output
    data = png.read_bytes()
    assert data.startswith(PNG_MAGIC) and len(data) > 500
    assert result.output.splitlines()[-2:] == [f"wrote urdf: {urdf}", f"wrote image: {png}"]
    client = pb.connect(pb.DIRECT)
    try:
        body_id = pb.loadURDF(str(urdf), physicsClientId=client)
        joints = develop(sample_genotype(3), BodySettings(), 3).body.joints
        revolute = [
            i
            for i in range(pb.getNumJoints(body_id, physicsClientId=client))
            if pb.getJointInfo(body_id, i, physicsClientId=client)[2] == pb.JOINT_REVOLUTE
        ]
        assert len(revolute) == joints
    finally:
        pb.disconnect(client)


def test_unwritable_path_is_a_one_line_error(tmp_path: Path) -> None:
    target = tmp_path / "missing" / "robot.urdf"
    result = CliRunner().invoke(cli, ["sample", "--seed", "1", "--urdf", str(target)])
    assert result.exit_code != 0
    assert "robot.urdf" in result.output
    assert "Traceback" not in result.output


def test_seed_must_be_an_integer() -> None:
    result = CliRunner().invoke(cli, ["sample", "--seed", "abc"])
    assert result.exit_code == 2
    assert "seed" in result.output.lower()


def test_negative_seed_is_a_usage_error() -> None:
    # numpy refuses negative seeds; the option says so before a traceback could.
    result = CliRunner().invoke(cli, ["sample", "--seed", "-1"])
    assert result.exit_code == 2
    assert "--seed" in result.output and ">=0" in result.output.replace(" ", "")
    assert "Traceback" not in result.output


def test_the_drawing_takes_a_dpi_and_a_vector_format(tmp_path: Path) -> None:
    sizes = {}
    for dpi in (50, 100):
        png = tmp_path / f"robot-{dpi}.png"
        args = ["sample", "--seed", "3", "--png", str(png), "--dpi", str(dpi)]
        assert CliRunner().invoke(cli, args).exit_code == 0
        with Image.open(png) as picture:
            sizes[dpi] = picture.size
    assert sizes[100] == (2 * sizes[50][0], 2 * sizes[50][1])
    for suffix, magic in ((".svg", b"<?xml"), (".pdf", b"%PDF")):
        path = tmp_path / f"robot{suffix}"
        result = CliRunner().invoke(cli, ["sample", "--seed", "3", "--image", str(path), "--json"])
        assert result.exit_code == 0, result.output
        assert path.read_bytes().startswith(magic)
        assert json.loads(result.output)["files"] == {"image": str(path)}
