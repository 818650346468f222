"""Hue histograms: the integral histogram against cv2.calcHist, and the fitness equations."""

import cv2
import numpy as np
import pytest

from core.appearance import (
    EXCLUDED,
    BinScheme,
    IntegralHistogram,
    bhattacharyya,
    bhattacharyya_distance,
    bin_image,
    fitness_from_similarity,
    normalise,
    windows_to_xyxy,
)


def _random_image(seed: int, shape=(90, 120)) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.integers(0, 256, (*shape, 3), dtype=np.uint8)


@pytest.mark.parametrize("hue_bins", [8, 16, 32])
def test_integral_histogram_matches_calchist_on_every_window(hue_bins: int) -> None:
    image = _random_image(hue_bins)
    scheme = BinScheme(hue_bins, sat_min=0, val_min=0, grey_bins=0)
    hue = cv2.cvtColor(image, cv2.COLOR_BGR2HSV_FULL)[..., 0]
    origin = (20, 10)  # the region starts inside a larger frame
    integral = IntegralHistogram(bin_image(image, scheme), scheme.n_bins, origin)
    rng = np.random.default_rng(0)
    boxes = []
    for _ in range(50):
        x1, y1 = rng.integers(0, 100), rng.integers(0, 70)
        x2, y2 = x1 + rng.integers(1, 120 - x1 + 1), y1 + rng.integers(1, 90 - y1 + 1)
        boxes.append((x1 + origin[0], y1 + origin[1], x2 + origin[0], y2 + origin[1]))
    counts = integral.counts(np.array(boxes))
    for (x1, y1, x2, y2), row in zip(boxes, counts, strict=True):
        window = hue[y1 - origin[1] : y2 - origin[1], x1 - origin[0] : x2 - origin[0]]
        expected = cv2.calcHist([window], [0], None, [hue_bins], [0, 256]).ravel()
        np.testing.assert_array_equal(row, expected)


def test_windows_outside_the_region_are_clipped_to_it() -> None:
    image = _random_image(1, (40, 40))
    scheme = BinScheme(16, 0, 0, 0)
    integral = IntegralHistogram(bin_image(image, scheme), scheme.n_bins)
    inside = integral.counts(np.array([[0, 0, 40, 40]]))
    overhanging = integral.counts(np.array([[-30, -30, 90, 90]]))
    np.testing.assert_array_equal(inside, overhanging)
    assert inside.sum() == 1600
    assert integral.counts(np.array([[50, 50, 60, 60]])).sum() == 0


def test_unreliable_hue_goes_to_grey_and_dark_bins_or_is_excluded() -> None:
    image = np.zeros((1, 3, 3), np.uint8)
    image[0, 0] = (0, 0, 255)  # saturated red: a hue bin
    image[0, 1] = (128, 128, 128)  # grey: no saturation
    image[0, 2] = (5, 5, 10)  # dark
    # Two brightness bins: V 0..127 -> 16, 128..255 -> 17 (grey V=128, dark V=10).
    with_bins = bin_image(image, BinScheme(16, sat_min=40, val_min=40, grey_bins=2))
    assert with_bins.tolist() == [[0, 17, 16]]
    four = bin_image(image, BinScheme(16, sat_min=40, val_min=40, grey_bins=4))
    assert four.tolist() == [[0, 18, 16]]
    excluded = bin_image(image, BinScheme(16, sat_min=40, val_min=40, grey_bins=0))
    assert excluded.tolist() == [[0, EXCLUDED, EXCLUDED]]


def test_bhattacharyya_equations() -> None:
    p = normalise(np.array([1.0, 1.0, 0.0, 0.0]))
    q = normalise(np.array([0.0, 1.0, 1.0, 0.0]))
    assert bhattacharyya(p, p) == pytest.approx(1.0)
    assert bhattacharyya(p, q) == pytest.approx(0.5)  # sqrt(.5 * .5) in the one shared bin
    assert bhattacharyya_distance(0.5) == pytest.approx(np.sqrt(0.5))
    assert fitness_from_similarity(np.array(0.5), 1e-3) == pytest.approx(1 / np.sqrt(0.5))
    # Identical histograms: D = 0, so F is capped by the guard instead of dividing by zero.
    assert fitness_from_similarity(np.array(1.0), 1e-3) == pytest.approx(1000.0)
    assert np.isfinite(fitness_from_similarity(np.array(1.0 + 1e-12), 1e-3))
    # An empty histogram normalises to zeros (a defined result, not NaN).
    assert normalise(np.zeros(4)).tolist() == [0, 0, 0, 0]


def test_windows_to_xyxy_rounds_centre_size_to_pixels() -> None:
    assert windows_to_xyxy(np.array([[10.0, 20.0, 4.0, 6.0]])).tolist() == [[8, 17, 12, 23]]


def test_window_similarity_is_bc_of_the_window_minus_weighted_bc_of_its_ring() -> None:
    from core.appearance import window_similarity

    image = _random_image(5, (60, 80))
    scheme = BinScheme(8, 0, 0, 0)
    bins = bin_image(image, scheme)
    integral = IntegralHistogram(bins, scheme.n_bins)
    model = normalise(np.bincount(bins[10:30, 20:40].ravel(), minlength=8).astype(float))
    window = np.array([[30.0, 20.0, 20.0, 20.0]])  # x 20..40, y 10..30
    inner = normalise(np.bincount(bins[10:30, 20:40].ravel(), minlength=8).astype(float))
    outer = bins[5:35, 15:45]  # surround_pct 25: 5 px (25 % of 20) on every side
    ring = np.bincount(outer.ravel(), minlength=8) - np.bincount(
        bins[10:30, 20:40].ravel(), minlength=8
    )
    expected = bhattacharyya(inner, model) - 0.5 * bhattacharyya(
        normalise(ring.astype(float)), model
    )
    got = window_similarity(integral, window, model, surround_weight=0.5, surround_pct=25)
    assert got[0] == pytest.approx(expected)
    assert window_similarity(integral, window, model)[0] == pytest.approx(1.0)
