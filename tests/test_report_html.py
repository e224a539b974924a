"""The HTML report of a real evolution, opened in a real headless Chromium.

Chromium comes from the Debian package ``chromium`` (``.ci/run`` installs it). Without it
these tests skip on a workstation but fail in CI (``CI=true``), so CI never passes with
the browser checks silently left out.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Iterator
from html.parser import HTMLParser
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from browser import Page, chromium, find_chromium
from click.testing import CliRunner
from PIL import Image

from revolt.analysis import FIGURES
from revolt.cli import cli

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"

# Waits for every video to have a frame (or an error), then reports on each element.
CHECK_MEDIA = """
(async () => {
  const videos = await Promise.all([...document.querySelectorAll("video")].map(v =>
    new Promise(resolve => {
      const done = () => resolve({state: v.readyState, error: v.error && v.error.code,
                                  width: v.videoWidth, duration: v.duration});
      if (v.readyState >= 2 || v.error) { done(); return; }
      v.addEventListener("loadeddata", done, {once: true});
      v.addEventListener("error", done, {once: true});
      setTimeout(done, 20000);
    })));
  const images = [...document.images].map(i => ({alt: i.alt, complete: i.complete,
                                                  width: i.naturalWidth}));
  const headings = [...document.querySelectorAll("h3")].map(h => h.textContent);
  return {images, videos, headings, title: document.title};
})()
"""


@pytest.fixture(scope="module")
def browser_binary() -> str:
    found = find_chromium()
    if found is None:
        message = "no chromium on PATH (Debian: apt-get install chromium)"
        if os.environ.get("CI") == "true":
            pytest.fail(f"{message}; CI must run the browser tests")
        pytest.skip(message)
    return found


@pytest.fixture(scope="module")
def html_report(views_db: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("html-report")
    args = ["analyze", "--db", str(views_db), "--all", "--format", "html", "--out", str(out)]
    result = CliRunner().invoke(cli, [*args, "--video-seconds", "0.6"])
    assert result.exit_code == 0, result.output
    assert f"and {out / 'report.html'}" in result.output
    return out / "report.html"


def video_count(report: Path) -> int:
    """How many videos the report rendered (each is embedded in the page)."""
    count = len(list((report.parent / "videos").glob("*.mp4")))
    assert count >= 2  # the fastest robot of each experiment at least
    return count


@pytest.fixture
def page(browser_binary: str) -> Iterator[Page]:
    with chromium(browser_binary) as browser:
        yield browser.new_page()


def load(page: Page, path: Path) -> dict[str, Any]:
    """Open ``path`` and return what CHECK_MEDIA finds; raise on any page error."""
    page.send("Page.navigate", url=path.resolve().as_uri())
    page.wait_for("Page.loadEventFired")
    found: dict[str, Any] = page.evaluate(CHECK_MEDIA, timeout=60)
    exceptions = page.events("Runtime.exceptionThrown")
    errors = [e["entry"] for e in page.events("Log.entryAdded") if e["entry"]["level"] == "error"]
    console = [e for e in page.events("Runtime.consoleAPICalled") if e["type"] == "error"]
    assert exceptions == [] and errors == [] and console == []
    return found


def assert_every_element_resolves(found: dict[str, Any], videos: int) -> None:
    # Every figure, each a decoded image; every video playable with frames of its size.
    assert len(found["images"]) == len(FIGURES)
    for image in found["images"]:
        assert image["complete"] and image["width"] > 0, image
    assert len(found["videos"]) == videos
    for video in found["videos"]:
        assert video["error"] is None and video["state"] >= 2, video
        assert video["width"] == 240 and video["duration"] > 0.5


def test_the_page_loads_without_errors_and_every_image_and_video_resolves(
    page: Page, html_report: Path, tmp_path: Path
) -> None:
    found = load(page, html_report)
    assert found["title"] == "revolt analysis"
    assert_every_element_resolves(found, video_count(html_report))
    for name in FIGURES:
        assert name in found["headings"]
    shot = page.screenshot(tmp_path / "report.png")
    assert shot.read_bytes().startswith(PNG_SIGNATURE)
    with Image.open(shot) as image:
        width, height = image.size
        pixels = np.asarray(image.convert("L"), dtype=float)
    # The whole page, far longer than the window, and not a blank one.
    assert width >= 1000 and height > 3000
    assert pixels.std() > 20


def test_the_page_alone_is_enough(page: Page, html_report: Path, tmp_path: Path) -> None:
    # Copied on its own, without the figures, CSVs and videos beside it, it still shows all.
    alone = tmp_path / "elsewhere" / "report.html"
    alone.parent.mkdir()
    shutil.copy(html_report, alone)
    assert_every_element_resolves(load(page, alone), video_count(html_report))


class _Sources(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.sources: list[str] = []
        self.tags: set[str] = set()

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        self.tags.add(tag)
        self.sources += [v or "" for k, v in attrs if k == "src"]


def test_the_page_embeds_its_media_and_fetches_nothing(html_report: Path) -> None:
    parser = _Sources()
    parser.feed(html_report.read_text(encoding="utf-8"))
    assert len(parser.sources) == len(FIGURES) + video_count(html_report)
    assert all(
        src.startswith(("data:image/png;base64,", "data:video/mp4;base64,"))
        for src in parser.sources
    )
    assert not parser.tags & {"script", "link", "iframe"}
