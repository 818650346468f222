"""Particle swarm optimisation (paper 4.3, eq. 1-2), vectorised over particles.

Maximises a fitness over a box-bounded space. Positions and velocities are float64 arrays
(N, D); every random draw is per particle and per dimension from the caller's generator.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np

FitnessFn = Callable[[np.ndarray], np.ndarray]  # (N, D) positions -> (N,) fitness


@dataclass(frozen=True)
class Swarm:
    """positions, velocities, best_positions: (N, D); best_fitness: (N,)."""

    positions: np.ndarray
    velocities: np.ndarray
    best_positions: np.ndarray
    best_fitness: np.ndarray


@dataclass(frozen=True)
class PsoSettings:
    """Coefficients of eq. 1 and the search box. v_max, lower, upper: (D,)."""

    inertia: float
    cognitive: float
    social: float
    v_max: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    topology: Literal["global", "ring"] = "global"


def neighbourhood_best(
    best_positions: np.ndarray, best_fitness: np.ndarray, topology: Literal["global", "ring"]
) -> np.ndarray:
    """p_g for every particle: (N, D), or (1, D) for 'global' (the swarm's best, broadcast).
    'ring' takes the best of each particle and its two neighbours by index."""
    if topology == "global":
        return best_positions[np.argmax(best_fitness)][None, :]
    neighbours = np.stack(
        [
            np.roll(np.arange(len(best_fitness)), 1),
            np.arange(len(best_fitness)),
            np.roll(np.arange(len(best_fitness)), -1),
        ],
        axis=1,
    )
    winner = neighbours[np.arange(len(best_fitness)), np.argmax(best_fitness[neighbours], axis=1)]
    return best_positions[winner]


def init_swarm(positions: np.ndarray, fitness_fn: FitnessFn) -> tuple[Swarm, np.ndarray]:
    """A swarm at rest at `positions`; returns it and the fitness of those positions."""
    fitness = np.asarray(fitness_fn(positions), dtype=np.float64)
    return Swarm(
        positions.copy(), np.zeros_like(positions), positions.copy(), fitness.copy()
    ), fitness


def pso_step(
    swarm: Swarm,
    fitness_fn: FitnessFn,
    settings: PsoSettings,
    rng: np.random.Generator,
    pull: np.ndarray | None = None,
) -> tuple[Swarm, np.ndarray]:
    """One iteration; returns the new swarm and the fitness of its new positions.

    pull: (2, N, D) this step's (c1 * phi1, c2 * phi2) when the caller drew them (run_pso
    draws every step's at once: the same numbers, in the same order, as one draw per step)."""
    x, p = swarm.positions, swarm.best_positions
    g = neighbourhood_best(p, swarm.best_fitness, settings.topology)
    if pull is None:
        pull = rng.random((2, *x.shape)) * _coefficients(settings)
    # eq. 1, term by term in place: c1 * phi1 * (p - x) is (c1 * phi1) * (p - x), so the same
    # roundings as the sum written out; small arrays, so the cost is the number of numpy calls.
    v = settings.inertia * swarm.velocities
    toward = p - x
    toward *= pull[0]
    v += toward
    np.subtract(g, x, out=toward)
    toward *= pull[1]
    v += toward
    np.maximum(v, -settings.v_max, out=v)
    np.minimum(v, settings.v_max, out=v)
    moved = x + v  # eq. 2
    # Absorbing walls: a particle that would leave the box stops on the wall in that dimension
    # (outside the box is where clamping changed the position).
    x = np.maximum(moved, settings.lower)
    np.minimum(x, settings.upper, out=x)
    np.copyto(v, 0.0, where=x != moved)
    fitness = np.asarray(fitness_fn(x), dtype=np.float64)
    improved = fitness > swarm.best_fitness
    best_positions = np.where(improved[:, None], x, p)
    best_fitness = np.where(improved, fitness, swarm.best_fitness)
    return Swarm(x, v, best_positions, best_fitness), fitness


def _coefficients(settings: PsoSettings) -> np.ndarray:
    """(2, 1, 1) c1 and c2, to scale a step's (phi1, phi2) draws by."""
    return np.array([settings.cognitive, settings.social])[:, None, None]


def run_pso(
    positions: np.ndarray,
    fitness_fn: FitnessFn,
    settings: PsoSettings,
    iterations: int,
    rng: np.random.Generator,
) -> tuple[Swarm, np.ndarray, np.ndarray]:
    """Run `iterations` steps from `positions` (N, D), clipped into the box first.

    Returns the final swarm, every iteration's positions (T+1, N, D) and fitness (T+1, N).
    """
    start = np.clip(positions, settings.lower, settings.upper)
    swarm, fitness = init_swarm(start, fitness_fn)
    history = np.empty((iterations + 1, *start.shape))
    history_fitness = np.empty((iterations + 1, len(start)))
    history[0], history_fitness[0] = start, fitness
    pulls = rng.random((iterations, 2, *start.shape))
    pulls *= _coefficients(settings)
    for t in range(1, iterations + 1):
        swarm, fitness = pso_step(swarm, fitness_fn, settings, rng, pulls[t - 1])
        history[t], history_fitness[t] = swarm.positions, fitness
    return swarm, history, history_fitness
