"""Geometry sets and synthetic data shared by the inversion tests (not a test module)."""

from __future__ import annotations

import numpy as np

from pbrdf import Params
from pbrdf.batch import Geometry
from pbrdf.paper_geometries import section_31_set, training_set_7

__all__ = ["section_31_set", "synthetic", "training_set_7"]


def synthetic(
    params: Params,
    geometry: tuple[np.ndarray, np.ndarray, np.ndarray],
    *,
    shadowing: str = "improved_blinn",
) -> tuple[np.ndarray, np.ndarray]:
    """Noise-free (DoLP, F00) of the project's forward model."""
    result = Geometry(*geometry).evaluate(params.to_array()[None, :], shadowing=shadowing)
    return np.asarray(result.dolp)[0], np.asarray(result.f00)[0]


def measured(
    params: Params,
    geometry: tuple[np.ndarray, np.ndarray, np.ndarray],
    *,
    seed: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(DoLP, BRDF, true F00): the first two as a rig measures them, the model's values with
    Gaussian noise, DoLP 0.005 absolute (clipped to [0, 1]) then BRDF 1 % relative, drawn in
    that order from one generator seeded `seed`."""
    dolp, f00 = synthetic(params, geometry)
    rng = np.random.default_rng(seed)
    noisy = np.clip(dolp + 0.005 * rng.standard_normal(dolp.size), 0.0, 1.0)
    return noisy, f00 * (1.0 + 0.01 * rng.standard_normal(f00.size)), f00
