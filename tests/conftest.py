"""Shared fixtures; pytest rewrites the asserts in tests/support.py too, as it does in the test
modules that use it."""

from collections.abc import Iterator

import pytest

pytest.register_assert_rewrite("support")

from support import CHROMIUM, CHROMIUM_ARGS  # noqa: E402  (after the rewrite hook)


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
