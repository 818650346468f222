"""The Bayes filter (paper 4.5, eq. 7-9): pick, among the candidates that passed the fitness
threshold, the one whose motion agrees best with the target's."""

from __future__ import annotations

from typing import Literal

import numpy as np


def motion_distance(
    candidate_centres: np.ndarray, previous_centre: np.ndarray, target_motion: np.ndarray
) -> np.ndarray:
    """D(V_i, V_g): Euclidean distance between each candidate's motion vector (its shift from
    the previous tracked position) and the target's motion vector. (m, 2) -> (m,)."""
    motion = candidate_centres - previous_centre
    return np.linalg.norm(motion - target_motion, axis=1)


def select_candidate(
    candidate_centres: np.ndarray,
    candidate_fitness: np.ndarray,
    previous_centre: np.ndarray,
    target_motion: np.ndarray,
    *,
    method: Literal["nearest_motion", "posterior"],
    eps: float,
    motion_sigma_px: float,
) -> int:
    """Index of the winning candidate, or -1 when there are none.

    'nearest_motion' is the paper's rule: p(V_i | V_g) = k / D(V_i, V_g) (eq. 9), so the
    candidate nearest in motion wins whatever its fitness (ties go to the fitter one).
    'posterior' keeps the fitness as the likelihood (eq. 7 without dropping H) and a Gaussian
    motion prior: p ~ F_i * exp(-D^2 / 2 sigma^2).
    """
    if len(candidate_centres) == 0:
        return -1
    distance = motion_distance(candidate_centres, previous_centre, target_motion)
    if method == "nearest_motion":
        p = 1.0 / np.maximum(distance, eps)  # eq. 9 with k = 1
        best = np.flatnonzero(p == p.max())
        return int(best[np.argmax(candidate_fitness[best])])
    log_p = np.log(np.maximum(candidate_fitness, eps)) - distance**2 / (2.0 * motion_sigma_px**2)
    return int(np.argmax(log_p))
