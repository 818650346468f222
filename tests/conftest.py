"""Fixtures shared by the test modules, and the `real_data` marker's skip.

A module provides `samples_dir` (the clips its server sees) and gets `settings` and `client` (an
in-process app on them) from here; it overrides `settings` to change them. pytest rewrites the
asserts in tests/support.py too, as it does in the test modules that use it.
"""

from collections.abc import Iterator
from pathlib import Path

import pytest

pytest.register_assert_rewrite("support")

from fastapi.testclient import TestClient  # noqa: E402
from mjpeg_server import MjpegServer  # noqa: E402
from support import CHROMIUM, CHROMIUM_ARGS, DATA_ENV, REPO, SHARED_DATA, make_settings  # noqa: E402

from server.app import create_app  # noqa: E402
from server.settings import Settings  # noqa: E402


def pytest_runtest_setup(item: pytest.Item) -> None:
    """Skip a `real_data("<folder>")` test, naming the folder, when the shared data lacks it."""
    for marker in item.iter_markers("real_data"):
        for folder in marker.args:
            if not (SHARED_DATA / folder).is_dir():
                pytest.skip(f"{SHARED_DATA / folder} is not present (set {DATA_ENV})")


@pytest.fixture
def settings(tmp_path: Path, samples_dir: Path) -> Settings:
    """In-process server settings on the module's `samples_dir` (make_settings' defaults)."""
    return make_settings(tmp_path, samples_dir)


@pytest.fixture
def client(settings: Settings) -> Iterator[TestClient]:
    """The app on `settings`, its lifespan running (job runner started, then stopped)."""
    with TestClient(create_app(settings)) as test_client:
        yield test_client


@pytest.fixture(scope="module")
def browser() -> Iterator[object]:
    """Headless Debian Chromium driven by Playwright, one per test module."""
    sync_api = pytest.importorskip(
        "playwright.sync_api", reason="the playwright package is not installed"
    )
    with sync_api.sync_playwright() as playwright:
        instance = playwright.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        try:
            yield instance
        finally:
            instance.close()


@pytest.fixture(scope="module")
def camera() -> Iterator[MjpegServer]:
    """The MJPEG camera fixture (tests/mjpeg_server.py) serving samples/three_movers, one per
    test module (a module may stop and restart it)."""
    server = MjpegServer(REPO / "samples" / "three_movers" / "video.mp4").start()
    yield server
    server.stop()
