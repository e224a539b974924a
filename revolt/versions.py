"""What a result depends on besides its inputs: the platform and the library versions.

PyBullet (and MuJoCo) give bit-identical results for the same inputs on the same platform;
another machine type, OS, Python, numpy or engine version may differ in the last bits.
Each experiment records :func:`platform_info` when it is created, and the regression check
and replays compare with it to name the version that changed.
"""

from __future__ import annotations

import importlib.metadata
import platform
from collections.abc import Mapping

from revolt.sim import ENGINES, engine_version

__all__ = ["platform_differences", "platform_info"]


def platform_info() -> dict[str, str]:
    """Machine, OS, Python, numpy and engine versions of this process."""
    info = {
        "machine": platform.machine(),
        "system": platform.system(),
        "python": platform.python_version(),
        "numpy": importlib.metadata.version("numpy"),
    }
    for name in ENGINES:
        info[name] = engine_version(name)
    return info


def platform_differences(
    recorded: Mapping[str, str], current: Mapping[str, str] | None = None
) -> list[str]:
    """``"name recorded -> current"`` for each entry that differs (both sides known).

    An entry the recording lacks (an older database, an engine added since) is not a
    difference: there is nothing to compare it with.
    """
    now = platform_info() if current is None else current
    return [
        f"{name} {value} -> {now[name]}"
        for name, value in recorded.items()
        if name in now and now[name] != value
    ]
