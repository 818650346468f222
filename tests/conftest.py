"""pytest rewrites the asserts in tests/support.py too, as it does in the test modules that use it."""

import pytest

pytest.register_assert_rewrite("support")
