"""The testing helpers' own arithmetic (tests/support.py), checked by hand."""

import math

import pytest
from support import percentile


def test_percentile_takes_percent_and_returns_the_nearest_rank() -> None:
    values = [50.0, 10.0, 40.0, 20.0, 30.0]  # sorted: 10 20 30 40 50, indices 0-4
    assert [percentile(values, p) for p in (0, 25, 50, 75, 100)] == [10, 20, 30, 40, 50]
    assert percentile(values, 99) == 50  # index round(3.96) = 4
    assert math.isnan(percentile([], 50))
    with pytest.raises(ValueError, match="percent"):
        percentile(values, 250)
