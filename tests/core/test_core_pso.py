"""PSO on functions with known optima, and the Bayes filter's choice."""

import numpy as np
import pytest

from core.bayes import select_candidate
from core.pso import PsoSettings, neighbourhood_best, run_pso


def _settings(dim: int, topology: str = "global", bound: float = 5.0) -> PsoSettings:
    return PsoSettings(
        inertia=0.7298,
        cognitive=1.49618,
        social=1.49618,
        v_max=np.full(dim, bound),
        lower=np.full(dim, -bound),
        upper=np.full(dim, bound),
        topology=topology,
    )  # type: ignore[arg-type]


@pytest.mark.parametrize("topology", ["global", "ring"])
def test_pso_finds_the_maximum_of_a_shifted_sphere(topology: str) -> None:
    optimum = np.array([1.5, -2.0, 0.5, 3.0])

    def fitness(x: np.ndarray) -> np.ndarray:
        return -((x - optimum) ** 2).sum(axis=1)

    rng = np.random.default_rng(3)
    start = rng.uniform(-5, 5, (30, 4))
    swarm, history, history_fitness = run_pso(start, fitness, _settings(4, topology), 80, rng)
    best = swarm.best_positions[np.argmax(swarm.best_fitness)]
    np.testing.assert_allclose(best, optimum, atol=1e-2)
    assert history.shape == (81, 30, 4) and history_fitness.shape == (81, 30)
    # Personal bests never get worse.
    assert np.all(np.diff(np.maximum.accumulate(history_fitness, axis=0), axis=0) >= 0)


def test_pso_finds_the_global_maximum_of_a_multimodal_function() -> None:
    # Rastrigin in 2-D has its global optimum at 0 among many local ones.
    def fitness(x: np.ndarray) -> np.ndarray:
        return -(10 * x.shape[1] + (x**2 - 10 * np.cos(2 * np.pi * x)).sum(axis=1))

    rng = np.random.default_rng(7)
    swarm, _, _ = run_pso(rng.uniform(-5, 5, (40, 2)), fitness, _settings(2), 150, rng)
    np.testing.assert_allclose(
        swarm.best_positions[np.argmax(swarm.best_fitness)], [0, 0], atol=0.05
    )


def test_absorbing_bounds_keep_particles_inside() -> None:
    def fitness(x: np.ndarray) -> np.ndarray:  # optimum far outside the box
        return x.sum(axis=1)

    rng = np.random.default_rng(0)
    swarm, history, _ = run_pso(
        rng.uniform(-1, 1, (10, 2)), fitness, _settings(2, bound=1.0), 30, rng
    )
    assert history.min() >= -1.0 and history.max() <= 1.0
    np.testing.assert_allclose(swarm.best_positions[np.argmax(swarm.best_fitness)], [1, 1])


def test_same_seed_same_swarm() -> None:
    def fitness(x: np.ndarray) -> np.ndarray:
        return -(x**2).sum(axis=1)

    runs = [
        run_pso(
            np.random.default_rng(1).uniform(-5, 5, (8, 3)),
            fitness,
            _settings(3),
            10,
            np.random.default_rng(42),
        )[1]
        for _ in range(2)
    ]
    np.testing.assert_array_equal(runs[0], runs[1])


def test_ring_neighbourhood_takes_the_best_of_each_particle_and_its_two_neighbours() -> None:
    positions = np.arange(5, dtype=float)[:, None]
    fitness = np.array([5.0, 1.0, 2.0, 0.0, 3.0])
    g = neighbourhood_best(positions, fitness, "ring")[:, 0]
    assert g.tolist() == [0, 0, 2, 4, 0]
    assert (
        np.broadcast_to(neighbourhood_best(positions, fitness, "global"), positions.shape)[
            :, 0
        ].tolist()
        == [0] * 5
    )


def test_bayes_picks_the_candidate_nearest_in_motion() -> None:
    previous = np.array([100.0, 100.0])
    target_motion = np.array([5.0, 0.0])
    centres = np.array([[105.0, 100.0], [90.0, 100.0], [120.0, 100.0]])
    fitness = np.array([2.0, 9.0, 9.0])  # the paper's rule ignores fitness once past the threshold
    assert (
        select_candidate(
            centres,
            fitness,
            previous,
            target_motion,
            method="nearest_motion",
            eps=1e-6,
            motion_sigma_px=10,
        )
        == 0
    )
    # 'posterior' weighs fitness too: a much fitter candidate 10 px off wins over a weak exact one.
    assert (
        select_candidate(
            centres[:2] * [1, 1] + [[0, 0], [25, 0]],
            np.array([1.1, 9.0]),
            previous,
            target_motion,
            method="posterior",
            eps=1e-6,
            motion_sigma_px=10,
        )
        == 1
    )
    assert (
        select_candidate(
            np.zeros((0, 2)),
            np.zeros(0),
            previous,
            target_motion,
            method="nearest_motion",
            eps=1e-6,
            motion_sigma_px=10,
        )
        == -1
    )
