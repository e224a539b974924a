"""The config reference of the documentation site, generated from the settings classes.

docs/_ext/config_reference.py lists no key by hand: these tests check that its tables hold
every key the config loader accepts, that each range is what the loader answers to a config
file, and that a change to the settings (here an engine registered with a section of its
own) shows in the tables without touching the generator.
"""

from __future__ import annotations

import importlib.util
import re
import sys
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType

import pytest

from revolt.config import load_config
from revolt.errors import ConfigError
from revolt.sim import registry
from revolt.sim.checks import check_range
from revolt.typecheck import field_hints

DOCS = Path(__file__).resolve().parents[1] / "docs"


def _generator() -> ModuleType:
    spec = importlib.util.spec_from_file_location(
        "config_reference", DOCS / "_ext" / "config_reference.py"
    )
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules["config_reference"] = module
    spec.loader.exec_module(module)
    return module


reference = _generator()


def _tables() -> dict[str, dict[str, object]]:
    return {table: {k.key: k for k in found} for table, _, found in reference.everything()}


def test_every_key_the_loader_accepts_is_in_the_tables() -> None:
    tables = _tables()
    for table, cls in reference.sections():
        assert set(tables[table]) == set(field_hints(cls)), table
    assert set(tables[""]) == {"seed", "repetitions"}
    assert {"simulation", "evolution", "task", "executor", "genotype", "body"} <= set(tables)


def test_defaults_types_and_units_are_the_classes() -> None:
    simulation = _tables()["simulation"]
    duration = simulation["duration"]
    assert (duration.type, duration.default, duration.unit) == ("number", "60.0", "s")
    assert simulation["engine"].allowed == "one of " + ", ".join(
        repr(name) for name in registry.names()
    )
    # An engine's own keys, spelt as a config writes them, with their section's default.
    assert simulation["solver_iterations"].default == "50"
    assert simulation["mujoco_integrator"].type == "string"
    # A key added after results were first stored says what its absence means.
    assert simulation["contact_threshold"].legacy.startswith("0.02 (before ")
    assert _tables()["executor"]["address"].default == "absent"


def _config_error(tmp_path: Path, table: str, line: str) -> str:
    path = tmp_path / "experiments.toml"
    path.write_text(f"[protocol.{table}]\n{line}\n[experiments.one]\n", encoding="utf-8")
    with pytest.raises(ConfigError) as caught:
        load_config(path)
    return re.sub(r"\s*\(got .*\)$", "", caught.value.problem).removeprefix("must be ")


@pytest.mark.parametrize(
    ("table", "key", "line"),
    [
        ("simulation", "duration", "duration = -5.0"),
        ("simulation", "power", 'power = "typo"'),
        ("task", "amplitude", "amplitude = 3.0"),
        ("executor", "workers", "workers = -1"),
    ],
)
def test_a_range_is_what_the_loader_tells_a_config_file(
    tmp_path: Path, table: str, key: str, line: str
) -> None:
    said = _config_error(tmp_path, table, line)
    assert said in _tables()[table][key].allowed.split("; ")


@dataclass(frozen=True)
class GripSettings:
    """A made-up engine's own settings, with a range check of its own."""

    grip: float = 0.25

    def __post_init__(self) -> None:
        check_range("grip", self.grip, 0.0, 2.0, "N")


def test_an_engine_registered_later_shows_with_its_keys_and_range() -> None:
    registry.register(
        registry.EngineEntry(name="gripper", module=__name__, attribute="X", settings=GripSettings)
    )
    try:
        grip = _tables()["simulation"]["gripper_grip"]
        assert (grip.default, grip.unit, grip.allowed) == ("0.25", "N", "a number in (0, 2] N")
        assert "'gripper'" in _tables()["simulation"]["engine"].allowed
    finally:
        registry._ENTRIES.pop("gripper")
    assert "gripper_grip" not in _tables()["simulation"]


def test_the_page_shows_every_section_as_a_table() -> None:
    text = "\n".join(
        line for table, cls, found in reference.everything()
        for line in reference.markdown(table, cls, found)
    )  # fmt: skip
    assert text.count("| key | type | default | unit | allowed |") == len(reference.sections()) + 1
    assert "{py:class}`revolt.sim.SimSettings`" in text
    assert "| `duration` | number | `60.0` | s | a number in (0, 3600] s |" in text
