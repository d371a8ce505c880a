"""
Automatic gain tuning with differential evolution on the batched simulator.

Thesis 6.2 proposes nature-inspired tuning (PSO, GA); scipy's differential
evolution is an evolutionary method of that family.  Each generation's whole
population is simulated as one batch (``vectorized=True``).  The objective
of a gain set is

    J = T / T0 + w_chattering C / C0 + w_peak P / P0

with T the tracking term (ITAE or RMSE, summed over joints), C the chattering
index and P the peak effort (summed and maxed over inputs), each divided by
its value for the starting gains, so J = 1 + w_chattering + w_peak at the
start.  With ``samples`` > 1 every gain set is scored on that many perturbed
plants (``robustness.sample_plants``) and J is their mean, so the result is
robust rather than tuned to one model.  A diverged run scores ``PENALTY``.
"""

from typing import Callable, Dict, Optional

import numpy as np
from scipy.optimize import differential_evolution

from .cluster import simulate_study
from .robustness import sample_plants
from ..config import RunConfig

PENALTY = 1e6


def bounds(config: RunConfig) -> Dict[str, tuple]:
    """Return {gain: (low, high)}: the ``tune`` ranges the run's controller declares."""
    cls = config.system.controller_class(config.controller)
    return {p.name: p.tune for p in cls.PARAMS if p.tune}


def tunable(system) -> list:
    """Return the names of ``system``'s controllers that declare tuning ranges."""
    return [name for name, cls in system.controllers.items() if any(p.tune for p in cls.PARAMS)]


class Tuner:
    """Map between gain dicts and DE vectors, and score populations in batches."""

    def __init__(self, config: RunConfig, objective: str = 'itae', duration: float = 3.0,
                 samples: int = 1, spread: float = 0.2, seed: int = 0,
                 w_chattering: float = 0.1, w_peak: float = 0.1, engine=None):
        """
        Set up the search space from the gains' ``tune`` ranges and score the start.

        ``engine`` (a ``cluster.Engine``) runs each generation's chunks.
        """
        ranges = bounds(config)
        if not ranges:
            raise ValueError(f'no tuning ranges for {config.controller} on '
                             f'{config.system.name}; tunable: '
                             f'{", ".join(tunable(config.system))}')
        self.config = config
        self.objective = objective
        self.duration = duration
        self.w_chattering, self.w_peak = w_chattering, w_peak
        self.engine = engine
        self.plants = sample_plants(config, samples, spread, seed) if samples > 1 else [{}]
        controller = config.build_controller()
        self.start = {name: controller.params[name] for name in ranges}
        self.layout = []  # (gain name, element index or None)
        self.bounds = []
        for name, (low, high) in ranges.items():
            value = self.start[name]
            if isinstance(value, tuple):
                for index in range(len(value)):
                    self.layout.append((name, index))
                    self.bounds.append((low, high))
            else:
                self.layout.append((name, None))
                self.bounds.append((low, high))
        self.scale = None
        raw = self._raw(self.vector(self.start)[:, None])
        # normalize by the starting gains' terms (by 1 where those diverged)
        self.scale = np.where(np.isfinite(raw[:, 0]), np.maximum(raw[:, 0], 1e-12), 1.0)
        self.evaluations = 0

    def vector(self, gains: dict) -> np.ndarray:
        """Return the DE vector of a gain dict."""
        return np.array([gains[name][index] if index is not None else gains[name]
                         for name, index in self.layout], dtype=float)

    def gains(self, vector) -> dict:
        """Return the gain dict of a DE vector."""
        out = {}
        for (name, index), value in zip(self.layout, vector):
            if index is None:
                out[name] = float(value)
            else:
                current = list(out.get(name, self.start[name]))
                current[index] = float(value)
                out[name] = tuple(current)
        return out

    def _raw(self, population: np.ndarray) -> np.ndarray:
        """Return (3, S) raw terms [tracking, chattering, peak] averaged over the plants."""
        size = population.shape[1]
        members = [self.gains(population[:, s]) for s in range(size)]
        gains = [m for m in members for _ in self.plants]
        plants = [p for _ in members for p in self.plants]
        result = simulate_study(self.engine, self.config, plants, gains, duration=self.duration)
        tracking = result.itae if self.objective == 'itae' else result.rmse
        terms = np.vstack((tracking.sum(axis=1), result.chattering.sum(axis=1),
                           result.effort_peak.max(axis=1)))
        terms[:, result.diverged] = np.nan
        return terms.reshape(3, size, len(self.plants)).mean(axis=2)

    def __call__(self, population: np.ndarray) -> np.ndarray:
        """Score a population of shape (n_gains, S); vectorized differential evolution."""
        population = np.atleast_2d(population)
        if population.shape[0] != len(self.layout):
            population = population.T
        self.evaluations += population.shape[1] * len(self.plants)
        raw = self._raw(population) / self.scale[:, None]
        score = raw[0] + self.w_chattering * raw[1] + self.w_peak * raw[2]
        return np.where(np.isfinite(score), score, PENALTY)


def tune(config: RunConfig, budget: int = 200, popsize: int = 5, seed: int = 0,
         progress: Optional[Callable[[int, int, float], None]] = None, **options) -> dict:
    """
    Run differential evolution within ``budget`` simulations; return the result.

    ``progress(generation, generations, best objective)`` is called after each generation.
    """
    tuner = Tuner(config, seed=seed, **options)
    before = float(tuner(tuner.vector(tuner.start)[:, None])[0])
    dims = len(tuner.layout)
    per_generation = popsize * dims * len(tuner.plants)
    maxiter = max(1, budget // per_generation - 1)
    generation = [0]

    def callback(intermediate_result):
        generation[0] += 1
        if progress:
            progress(generation[0], maxiter, float(intermediate_result.fun))

    start = np.clip(tuner.vector(tuner.start), [b[0] for b in tuner.bounds],
                    [b[1] for b in tuner.bounds])
    found = differential_evolution(tuner, tuner.bounds, vectorized=True, updating='deferred',
                                   popsize=popsize, maxiter=maxiter, seed=seed, polish=False,
                                   x0=start, callback=callback, tol=0.0)
    after = float(found.fun)
    best = tuner.gains(found.x) if after < before else dict(tuner.start)
    return {'gains': best, 'before': before, 'after': min(after, before),
            'start': tuner.start, 'generations': generation[0],
            'evaluations': tuner.evaluations}


def params_document(config: RunConfig, result: dict) -> dict:
    """Return the tuned gains in the params-file layout (loadable by simulate and ROS)."""
    gains = {k: list(v) if isinstance(v, tuple) else v for k, v in result['gains'].items()}
    return {config.controller: {'ros__parameters': gains}}
