"""MuJoCo's profiling timers, off while revolt steps its robots.

MuJoCo times each stage of a step through its C global ``mjcb_time`` (no timer runs when
it is NULL), and the Python bindings put a clock there that is read some 30 times a step:
a few percent of a step, for ``MjData.timer`` figures that revolt never reads. The timers
enter no state, so the states are the same bits with them or without
(tests/test_mujoco_evolved.py).
"""

from __future__ import annotations

import ctypes
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import mujoco

__all__ = ["timers_off"]

_slot: list[Any] = []  # ``mjcb_time`` once looked up (None where it was not found)


@contextmanager
def timers_off() -> Iterator[None]:
    """MuJoCo's timers off in the block, then as they were; a clock that someone set
    (``mujoco.set_mjcb_time``, a profile's) stays theirs and keeps timing."""
    slot = _timer_slot()
    if slot is None or mujoco.get_mjcb_time() is not None:
        yield
        return
    clock = slot.value
    slot.value = None
    try:
        yield
    finally:
        slot.value = clock


def _timer_slot() -> Any:
    """``mjcb_time`` in the MuJoCo library the bindings loaded, or None if not found."""
    if not _slot:
        folder = Path(mujoco.__file__).parent
        names = ("libmujoco.so*", "libmujoco*.dylib", "mujoco.dll")
        found = [path for name in names for path in sorted(folder.glob(name))]
        slot = None
        try:
            if found:
                slot = ctypes.c_void_p.in_dll(ctypes.CDLL(str(found[0])), "mjcb_time")
        except (OSError, ValueError):
            slot = None
        _slot.append(slot)
    return _slot[0]
