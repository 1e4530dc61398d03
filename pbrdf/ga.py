"""A real-coded genetic algorithm for box-bounded minimisation with a batched objective.

The objective takes the whole population at once, an ``(M, D)`` array of points inside the
box, and returns ``(M,)`` values (lower is better): one call per generation, so a vectorised
model pays its per-call overhead once per generation, not once per individual.

Operators (all in the unit cube, mapped affinely onto the box, so every gene has the same
scale whatever its physical units):

* initial population: Latin hypercube sample (every gene's range is covered evenly), plus
  any caller-given starting points;
* selection: binary tournament on objective value;
* crossover: simulated binary crossover (SBX, Deb & Agrawal 1995) in its bounded form,
  so children never leave the box and no clipping bias piles them onto the walls;
* mutation: bounded polynomial mutation (Deb & Goyal 1996);
* elitism: the ``elite`` best individuals pass to the next generation unchanged, so the
  best value never gets worse.

Convergence rule (stated, and reported as ``stop_reason``): stop when the best value has
improved by less than ``rel_tol * |best| + abs_tol`` over the last ``patience`` generations
("stalled"), or when the best value falls to ``target`` or below ("target"), or after
``max_generations`` ("max_generations"), or when the per-generation callback returns True
("cancelled").

Reproducible: every random draw comes from the one ``numpy.random.Generator`` passed in, in
a fixed order, so the same seed gives the same result.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

BatchObjective = Callable[[np.ndarray], np.ndarray]
GenerationCallback = Callable[[int, np.ndarray, float], "bool | None"]


@dataclass(frozen=True)
class GAConfig:
    """Tuning of the genetic algorithm; the defaults suit a handful of smooth-ish genes."""

    population_size: int = 32
    max_generations: int = 100
    elite: int = 2
    crossover_rate: float = 0.9
    eta_crossover: float = 10.0  # SBX distribution index: larger = children nearer parents
    mutation_rate: float | None = None  # per gene; None = 1 / D
    eta_mutation: float = 20.0
    patience: int = 8
    rel_tol: float = 1e-3
    abs_tol: float = 0.0
    target: float = -np.inf

    def __post_init__(self) -> None:
        if self.population_size < 4:
            raise ValueError(f"population_size must be ≥ 4, got {self.population_size}")
        if self.max_generations < 0:
            raise ValueError(f"max_generations must be ≥ 0, got {self.max_generations}")
        if not 0 <= self.elite < self.population_size:
            raise ValueError(
                f"elite must be in [0, population_size), got {self.elite} "
                f"for population_size {self.population_size}"
            )
        if not 0.0 <= self.crossover_rate <= 1.0:
            raise ValueError(f"crossover_rate must be in [0, 1], got {self.crossover_rate}")
        if self.mutation_rate is not None and not 0.0 <= self.mutation_rate <= 1.0:
            raise ValueError(f"mutation_rate must be in [0, 1], got {self.mutation_rate}")
        if self.eta_crossover < 0 or self.eta_mutation < 0:
            raise ValueError("eta_crossover and eta_mutation must be ≥ 0")
        if self.patience < 1:
            raise ValueError(f"patience must be ≥ 1, got {self.patience}")


@dataclass
class GAResult:
    """Outcome of one run; ``population`` is sorted best first."""

    population: np.ndarray
    values: np.ndarray
    generations: int
    n_evaluations: int
    stop_reason: str
    history: list[float] = field(default_factory=list)  # best value after each generation

    @property
    def best_x(self) -> np.ndarray:
        """The best member (a copy: the caller may move it)."""
        return self.population[0].copy()

    @property
    def best_value(self) -> float:
        return float(self.values[0])


def latin_hypercube(rng: np.random.Generator, m: int, d: int) -> np.ndarray:
    """``m`` points in the unit cube, one in each of ``m`` strata along every axis."""
    strata = np.stack([rng.permutation(m) for _ in range(d)], axis=1)
    return (strata + rng.random((m, d))) / m


def tournament(rng: np.random.Generator, values: np.ndarray, count: int) -> np.ndarray:
    """Indices of ``count`` binary-tournament winners (lower value wins)."""
    a = rng.integers(0, values.size, count)
    b = rng.integers(0, values.size, count)
    return np.where(values[a] <= values[b], a, b)


def sbx_crossover(
    rng: np.random.Generator, p1: np.ndarray, p2: np.ndarray, eta: float, rate: float
) -> tuple[np.ndarray, np.ndarray]:
    """Bounded simulated binary crossover of parent pairs in the unit cube."""
    pairs, d = p1.shape
    y1 = np.minimum(p1, p2)
    y2 = np.maximum(p1, p2)
    spread = y2 - y1
    # Same random numbers drawn whatever happens below, so the stream stays aligned.
    u = rng.random((pairs, d))
    swap = rng.random((pairs, d)) < 0.5
    cross_gene = rng.random((pairs, d)) < 0.5
    cross_pair = rng.random((pairs, 1)) < rate
    active = cross_pair & cross_gene & (spread > 1e-14)
    safe = np.where(active, spread, 1.0)
    power = 1.0 / (eta + 1.0)

    def betaq(beta: np.ndarray) -> np.ndarray:
        alpha = 2.0 - beta ** (-(eta + 1.0))
        low = (u * alpha) ** power
        high = (1.0 / np.maximum(2.0 - u * alpha, 1e-300)) ** power
        return np.where(u <= 1.0 / alpha, low, high)

    c1 = 0.5 * (y1 + y2 - betaq(1.0 + 2.0 * y1 / safe) * spread)
    c2 = 0.5 * (y1 + y2 + betaq(1.0 + 2.0 * (1.0 - y2) / safe) * spread)
    c1 = np.clip(c1, 0.0, 1.0)
    c2 = np.clip(c2, 0.0, 1.0)
    c1, c2 = np.where(swap, c2, c1), np.where(swap, c1, c2)
    return np.where(active, c1, p1), np.where(active, c2, p2)


def polynomial_mutation(
    rng: np.random.Generator, x: np.ndarray, eta: float, rate: float
) -> np.ndarray:
    """Bounded polynomial mutation in the unit cube, each gene mutated with ``rate``."""
    r = rng.random(x.shape)
    mutate = rng.random(x.shape) < rate
    power = 1.0 / (eta + 1.0)
    lower_side = r < 0.5
    # Deb's form with δ1 = x (distance to the lower wall), δ2 = 1 − x in the unit cube.
    d1 = x
    d2 = 1.0 - x
    val = np.where(
        lower_side,
        2.0 * r + (1.0 - 2.0 * r) * (1.0 - d1) ** (eta + 1.0),
        2.0 * (1.0 - r) + 2.0 * (r - 0.5) * (1.0 - d2) ** (eta + 1.0),
    )
    deltaq = np.where(lower_side, val**power - 1.0, 1.0 - val**power)
    return np.where(mutate, np.clip(x + deltaq, 0.0, 1.0), x)


def minimize(
    objective: BatchObjective,
    lower: np.ndarray,
    upper: np.ndarray,
    *,
    rng: np.random.Generator,
    config: GAConfig | None = None,
    initial: np.ndarray | None = None,
    on_generation: GenerationCallback | None = None,
) -> GAResult:
    """Minimise ``objective`` over the box ``[lower, upper]``.

    ``on_generation(generation, best_x, best_value)`` is called after the initial population
    (generation 0) and after every generation bred; returning True stops the run.
    """
    cfg = config or GAConfig()
    lower = np.asarray(lower, dtype=float)
    upper = np.asarray(upper, dtype=float)
    if lower.shape != upper.shape or lower.ndim != 1:
        raise ValueError("lower and upper must be 1-D arrays of equal length")
    if not np.all(upper > lower):
        raise ValueError("every upper bound must exceed its lower bound")
    d = lower.size
    width = upper - lower
    m = cfg.population_size
    rate = cfg.mutation_rate if cfg.mutation_rate is not None else 1.0 / d

    def evaluate(units: np.ndarray) -> np.ndarray:
        values = np.asarray(objective(lower + units * width), dtype=float).reshape(-1)
        if values.size != units.shape[0]:
            raise ValueError(
                f"objective returned {values.size} values for {units.shape[0]} individuals"
            )
        # A non-finite value (model failure) must never win a tournament.
        return np.where(np.isfinite(values), values, np.inf)

    units = latin_hypercube(rng, m, d)
    if initial is not None:
        seeds = (np.atleast_2d(np.asarray(initial, dtype=float)) - lower) / width
        seeds = np.clip(seeds, 0.0, 1.0)[:m]
        units[: seeds.shape[0]] = seeds
    values = evaluate(units)
    n_evaluations = m
    order = np.argsort(values, kind="stable")
    units, values = units[order], values[order]
    history = [float(values[0])]
    stop_reason = "max_generations"
    generation = 0

    def report() -> bool:
        if on_generation is None:
            return False
        return bool(on_generation(generation, lower + units[0] * width, float(values[0])))

    if report():
        stop_reason = "cancelled"
    elif values[0] <= cfg.target:
        stop_reason = "target"
    else:
        n_children = m - cfg.elite
        n_pairs = (n_children + 1) // 2
        while generation < cfg.max_generations:
            generation += 1
            parents = tournament(rng, values, 2 * n_pairs)
            c1, c2 = sbx_crossover(
                rng,
                units[parents[:n_pairs]],
                units[parents[n_pairs:]],
                cfg.eta_crossover,
                cfg.crossover_rate,
            )
            children = np.concatenate([c1, c2])[:n_children]
            children = polynomial_mutation(rng, children, cfg.eta_mutation, rate)
            child_values = evaluate(children)
            n_evaluations += n_children
            units = np.concatenate([units[: cfg.elite], children])
            values = np.concatenate([values[: cfg.elite], child_values])
            order = np.argsort(values, kind="stable")
            units, values = units[order], values[order]
            history.append(float(values[0]))
            if report():
                stop_reason = "cancelled"
                break
            if values[0] <= cfg.target:
                stop_reason = "target"
                break
            if generation >= cfg.patience:
                before = history[-1 - cfg.patience]
                if before - values[0] <= cfg.rel_tol * abs(values[0]) + cfg.abs_tol:
                    stop_reason = "stalled"
                    break

    return GAResult(
        population=lower + units * width,
        values=values,
        generations=generation,
        n_evaluations=n_evaluations,
        stop_reason=stop_reason,
        history=history,
    )
