"""Command-line parsing that several commands share: video sizes, the display for --gui,
and turning the library's setting names into the flags that set them."""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import sys
from collections.abc import Iterator, Mapping
from contextlib import contextmanager

from revolt.errors import ConfigError, UsageError

__all__ = ["flags_for", "parse_size", "require_display"]


@contextmanager
def flags_for(flags: Mapping[str, str]) -> Iterator[None]:
    """Name the flag, not the library's setting, in errors about settings a flag sets.

    The library says ``duration: ...``; the user typed ``--duration``, so that is what the
    message names.
    """
    try:
        yield
    except ConfigError as exc:
        flag = flags.get(exc.key)
        if flag is None:
            raise
        raise UsageError(f"{flag}: {exc.problem}") from None


def parse_size(text: str) -> tuple[int, int]:
    """``"320x240"`` -> ``(320, 240)``; both even (video codecs need it), 16 to 3840."""
    width, sep, height = text.lower().partition("x")
    if not (sep and width.isdigit() and height.isdigit()):
        raise UsageError(f"--size must look like 320x240 (got {text!r})")
    size = int(width), int(height)
    if not all(16 <= n <= 3840 and n % 2 == 0 for n in size):
        raise UsageError(f"--size width and height must be even numbers in 16..3840 (got {text})")
    return size


def require_display() -> None:
    """Raise :class:`UsageError` when PyBullet's GUI has no display to open on.

    On Linux the GUI is an X11 window, so it needs ``DISPLAY`` and an X server answering
    there: PyBullet itself ends the whole process when it cannot connect, so the display
    is tried first. Other systems always have a window system.
    """
    if not sys.platform.startswith("linux"):
        return
    display = os.environ.get("DISPLAY")
    if not display:
        raise UsageError(
            "--gui needs a display and DISPLAY is not set; use --video PATH to render "
            "the replay without one"
        )
    if not _display_answers(display):
        raise UsageError(
            f"--gui cannot open the display {display} (no X server answers there); "
            "use --video PATH to render the replay without one"
        )


def _display_answers(display: str) -> bool:
    """Whether an X server accepts a connection on ``display`` (through libX11)."""
    library = ctypes.util.find_library("X11")
    if library is None:  # PyBullet's window needs libX11 as well
        return False
    x11 = ctypes.CDLL(library)
    x11.XOpenDisplay.argtypes = [ctypes.c_char_p]
    x11.XOpenDisplay.restype = ctypes.c_void_p
    x11.XCloseDisplay.argtypes = [ctypes.c_void_p]
    handle = x11.XOpenDisplay(display.encode())
    if not handle:
        return False
    x11.XCloseDisplay(handle)
    return True
