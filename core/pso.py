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
    if pull is None:
        pull = rng.random((2, *swarm.positions.shape)) * _coefficients(settings)
    state = _SwarmState(swarm, settings)
    positions = np.empty_like(swarm.positions)
    fitness = state.advance(fitness_fn, pull, positions)
    return state.swarm(), fitness


class _SwarmState:
    """A swarm updated in place, step after step (the one implementation of eq. 1-2: small
    arrays, so the cost is the number of numpy calls, and in place there are fewer)."""

    def __init__(self, swarm: Swarm, settings: PsoSettings) -> None:
        self.settings = settings
        self.positions = swarm.positions
        self.velocities = swarm.velocities.copy()
        # (p_i, p_g): the personal bests and, filled each step, the neighbourhood's best.
        self.targets = np.empty((2, *swarm.positions.shape))
        self.targets[0] = swarm.best_positions
        self.best_fitness = swarm.best_fitness.copy()
        self._neg_v_max = -settings.v_max

    def advance(self, fitness_fn: FitnessFn, pull: np.ndarray, out: np.ndarray) -> np.ndarray:
        """One iteration with `pull` (2, N, D), its new positions written into `out` (N, D);
        returns their fitness."""
        settings, x, v, targets = self.settings, self.positions, self.velocities, self.targets
        if settings.topology == "global":
            targets[1] = targets[0][self.best_fitness.argmax()]
        else:
            targets[1] = neighbourhood_best(targets[0], self.best_fitness, settings.topology)
        # eq. 1 term by term: c1 * phi1 * (p - x) is (c1 * phi1) * (p - x), so the same
        # roundings as the sum written out, (w v + c1 phi1 (p - x)) + c2 phi2 (g - x).
        toward = targets - x
        toward *= pull
        v *= settings.inertia
        v += toward[0]
        v += toward[1]
        np.maximum(v, self._neg_v_max, out=v)
        np.minimum(v, settings.v_max, out=v)
        moved = x + v  # eq. 2
        # Absorbing walls: a particle that would leave the box stops on the wall in that dimension
        # (outside the box is where clamping changed the position).
        np.maximum(moved, settings.lower, out=out)
        np.minimum(out, settings.upper, out=out)
        np.copyto(v, 0.0, where=out != moved)
        self.positions = out
        fitness = np.asarray(fitness_fn(out), dtype=np.float64)
        improved = fitness > self.best_fitness
        np.copyto(targets[0], out, where=improved[:, None])
        np.copyto(self.best_fitness, fitness, where=improved)
        return fitness

    def swarm(self) -> Swarm:
        return Swarm(
            self.positions.copy(),
            self.velocities.copy(),
            self.targets[0].copy(),
            self.best_fitness.copy(),
        )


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
    state = _SwarmState(swarm, settings)
    for t in range(1, iterations + 1):
        # Each step's positions are written straight into their row of the history.
        history_fitness[t] = state.advance(fitness_fn, pulls[t - 1], history[t])
    return state.swarm(), history, history_fitness
