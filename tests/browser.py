"""A headless Chromium driven through the DevTools protocol over a pipe.

Chromium's ``--remote-debugging-pipe`` reads commands from file descriptor 3 and writes
answers and events to descriptor 4, each a JSON message ended by a NUL byte. Talking to it
needs nothing beyond the standard library (no driver binary, no websocket client, no
port to pick), and the browser dies with its pipes if the test process does.
"""

from __future__ import annotations

import base64
import fcntl
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from pathlib import Path
from typing import Any

# Headless in a container: no sandbox (often no user namespaces), no GPU, and nothing
# that reaches the network on its own, so a page that loads has loaded from disk.
FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-dev-shm-usage",
    "--mute-audio",
    "--remote-debugging-pipe",
)
BINARIES = ("chromium", "chromium-browser", "google-chrome")


def find_chromium() -> str | None:
    """The path of a Chromium (or Chrome) binary on PATH, or None."""
    for name in BINARIES:
        path = shutil.which(name)
        if path:
            return path
    return None


class BrowserError(RuntimeError):
    """The browser answered a command with an error, or did not answer in time."""


class Page:
    """One tab: send commands, collect the events they cause."""

    def __init__(self, browser: Chromium, session: str) -> None:
        self.browser = browser
        self.session = session

    def send(self, method: str, timeout: float = 30.0, **params: Any) -> dict[str, Any]:
        """Run a DevTools command in this tab and return its result."""
        return self.browser.send(method, timeout, session=self.session, **params)

    def wait_for(self, method: str, timeout: float = 30.0) -> dict[str, Any]:
        """Block until this tab emits the event ``method``; return its parameters."""
        return self.browser.wait_for(method, self.session, timeout)

    def events(self, method: str) -> list[dict[str, Any]]:
        """Parameters of every ``method`` event this tab has emitted so far."""
        return [
            e["params"]
            for e in self.browser.seen
            if e.get("sessionId") == self.session and e.get("method") == method
        ]

    def evaluate(self, expression: str, timeout: float = 30.0) -> Any:
        """The value of a JavaScript expression (promises are awaited)."""
        answer = self.send(
            "Runtime.evaluate",
            timeout,
            expression=expression,
            awaitPromise=True,
            returnByValue=True,
        )
        if "exceptionDetails" in answer:
            raise BrowserError(f"script failed: {answer['exceptionDetails']}")
        return answer["result"].get("value")

    def screenshot(self, path: Path) -> Path:
        """Save a PNG of the whole page, beyond the viewport."""
        answer = self.send("Page.captureScreenshot", format="png", captureBeyondViewport=True)
        path.write_bytes(base64.b64decode(answer["data"]))
        return path


class Chromium:
    """A running headless Chromium with a fresh profile; use :func:`chromium`."""

    def __init__(self, process: subprocess.Popen[bytes], to_browser: int, from_browser: int):
        self.process = process
        self._out = to_browser
        self._in = from_browser
        self._buffer = b""
        self._next_id = 0
        self.seen: list[dict[str, Any]] = []

    def send(
        self, method: str, timeout: float = 30.0, session: str | None = None, **params: Any
    ) -> dict[str, Any]:
        """Run a DevTools command and return its result (events seen meanwhile are kept)."""
        self._next_id += 1
        message: dict[str, Any] = {"id": self._next_id, "method": method, "params": params}
        if session is not None:
            message["sessionId"] = session
        os.write(self._out, json.dumps(message).encode() + b"\0")
        answer = self._read_until(lambda m: m.get("id") == self._next_id, timeout, method)
        if "error" in answer:
            raise BrowserError(f"{method}: {answer['error']}")
        result: dict[str, Any] = answer.get("result", {})
        return result

    def wait_for(self, method: str, session: str | None, timeout: float) -> dict[str, Any]:
        """The parameters of the first (already seen or coming) event ``method``."""
        for event in self.seen:
            if event.get("method") == method and event.get("sessionId") == session:
                self.seen.remove(event)
                self.seen.append(event)  # still listed in events(), but not matched again
                return dict(event["params"])
        found = self._read_until(
            lambda m: m.get("method") == method and m.get("sessionId") == session, timeout, method
        )
        return dict(found["params"])

    def new_page(self) -> Page:
        """Open a blank tab with page, runtime and log events switched on."""
        target = self.send("Target.createTarget", url="about:blank")["targetId"]
        session = self.send("Target.attachToTarget", targetId=target, flatten=True)["sessionId"]
        page = Page(self, session)
        for domain in ("Page", "Runtime", "Log"):
            page.send(f"{domain}.enable")
        return page

    def _read_until(self, wanted: Any, timeout: float, what: str) -> dict[str, Any]:
        deadline = time.monotonic() + timeout
        while True:
            while b"\0" in self._buffer:
                raw, self._buffer = self._buffer.split(b"\0", 1)
                message = json.loads(raw)
                if "method" in message:
                    self.seen.append(message)
                if wanted(message):
                    return dict(message)
            if time.monotonic() > deadline:
                raise BrowserError(f"no answer to {what} within {timeout:g} s")
            chunk = os.read(self._in, 1 << 20)
            if not chunk:
                raise BrowserError(f"the browser exited while waiting for {what}")
            self._buffer += chunk


@contextmanager
def chromium(binary: str, width: int = 1280, height: int = 900) -> Iterator[Chromium]:
    """Start a headless Chromium with a throw-away profile; stop it on exit."""
    # The browser reads our commands on its fd 3 and writes to its fd 4.
    commands_read, commands_write = _high_pipe()
    answers_read, answers_write = _high_pipe()
    with tempfile.TemporaryDirectory(prefix="revolt-chromium-") as profile:
        process = _launch(binary, profile, width, height, commands_read, answers_write)
        os.close(commands_read)
        os.close(answers_write)
        browser = Chromium(process, commands_write, answers_read)
        try:
            yield browser
        finally:
            _stop(browser)


def _high_pipe() -> tuple[int, int]:
    # Pipe ends above 4, so that moving them onto fds 3 and 4 never clobbers one another.
    ends = []
    for fd in os.pipe():
        ends.append(fcntl.fcntl(fd, fcntl.F_DUPFD_CLOEXEC, 10))
        os.close(fd)
    return ends[0], ends[1]


# Run in a fresh interpreter between fork and the browser: it moves the pipe ends onto
# fds 3 and 4 exactly, then becomes the browser. (A preexec hook would do the same in the
# test process, which is unsafe with threads; dash cannot redirect fds above 9.)
_TRAMPOLINE = """
import os, sys
reads, writes = int(sys.argv[1]), int(sys.argv[2])
os.dup2(reads, 3)
os.dup2(writes, 4)
os.execvp(sys.argv[3], sys.argv[3:])
"""


def _launch(
    binary: str, profile: str, width: int, height: int, reads: int, writes: int
) -> subprocess.Popen[bytes]:
    args = [binary, *FLAGS, f"--user-data-dir={profile}", f"--window-size={width},{height}"]
    return subprocess.Popen(
        [sys.executable, "-c", _TRAMPOLINE, str(reads), str(writes), *args, "about:blank"],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        pass_fds=(reads, writes),
    )


def _stop(browser: Chromium) -> None:
    with suppress(BrowserError, OSError):
        browser.send("Browser.close", timeout=10)
    try:
        browser.process.wait(timeout=15)
    except subprocess.TimeoutExpired:
        browser.process.kill()
        browser.process.wait()
    for fd in (browser._out, browser._in):
        os.close(fd)
