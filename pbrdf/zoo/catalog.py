"""The zoo's models as data: parameters, units, bounds, typical ranges, citations, and how
each maps onto the one internal parameter row the numpy reference and the kernels share.

Internal row (`INTERNAL`): n, k (the specular lobe's index n + i·k; k = 0 for a dielectric),
α (roughness), ks (specular weight), kd (diffuse albedo); plus the model's diffuse kind:
none, an ideal depolarising Lambertian, or a Lambertian seen through a smooth interface (the
Fresnel transmission Mueller matrices in and out). docs/models.md states every equation.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from pbrdf.microfacet import DISTRIBUTIONS
from pbrdf.model_declaration import ModelDeclaration
from pbrdf.params import ParamsError

INTERNAL: tuple[str, ...] = ("n", "k", "alpha", "ks", "kd")
#: Diffuse kinds (the kernels' mode numbers are the indices).
DIFFUSE_KINDS: tuple[str, ...] = ("none", "lambert", "transmitted")
DEFAULT_DISTRIBUTION = "ggx"


class ModelError(ValueError):
    """An unknown model, distribution or option, or an option the model does not take."""


class ParamNamesError(ParamsError):
    """A model's parameter mapping lacks names or has names the model does not take."""

    def __init__(self, model: str, missing: tuple[str, ...], extra: tuple[str, ...],
                 expected: tuple[str, ...]) -> None:
        self.model = model
        self.missing = missing
        self.extra = extra
        self.expected = expected
        self.field = (missing + extra)[0]
        self.value = None
        self.low = self.high = math.nan
        parts = []
        if missing:
            parts.append(f"missing {', '.join(missing)}")
        if extra:
            parts.append(f"unknown {', '.join(extra)}")
        ValueError.__init__(self, f"model {model!r} takes parameters {expected}: "
                            + "; ".join(parts))


@dataclass(frozen=True, kw_only=True)
class ZooSpec(ModelDeclaration):
    """One zoo model's description (the registry turns it into a `FitModel`)."""

    diffuse: str  # one of DIFFUSE_KINDS
    # Internal column ← the model's parameter name, or a constant.
    internal: Mapping[str, str | float]

    def to_internal(self, rows: np.ndarray) -> np.ndarray:
        """(M, len(names)) model rows → (M, 5) internal rows (`INTERNAL` order)."""
        out = np.empty((rows.shape[0], len(INTERNAL)), dtype=np.float64)
        for j, column in enumerate(INTERNAL):
            source = self.internal[column]
            out[:, j] = rows[:, self.names.index(source)] if isinstance(source, str) else source
        return out

    def check_rows(self, population: np.ndarray) -> np.ndarray:
        """An (M, p) float64 C-contiguous population, each value inside `bounds`."""
        pop = np.ascontiguousarray(population, dtype=np.float64)
        if pop.ndim == 1:
            pop = pop[None, :]
        if pop.ndim != 2 or pop.shape[1] != len(self.names):
            raise ValueError(f"population for model {self.name!r} must be shaped "
                             f"(M, {len(self.names)}) in order {self.names}, got {pop.shape}")
        low = np.array([self.bounds[n][0] for n in self.names])
        high = np.array([self.bounds[n][1] for n in self.names])
        bad = ~((pop >= low) & (pop <= high))  # NaN counts as bad
        if bad.any():
            row, col = np.argwhere(bad)[0]
            name = self.names[col]
            raise ParamsError(f"{name} (row {row})", float(pop[row, col]), *self.bounds[name])
        return pop

    def check_mapping(self, params: Mapping[str, float]) -> np.ndarray:
        """A name → value mapping as a (1, p) row: every name present, none extra, in bounds."""
        if not isinstance(params, Mapping):
            raise TypeError(f"params for model {self.name!r} must be a mapping of "
                            f"{self.names} to numbers, got {type(params).__name__}")
        missing = tuple(n for n in self.names if n not in params)
        extra = tuple(str(n) for n in params if n not in self.names)
        if missing or extra:
            raise ParamNamesError(self.name, missing, extra, self.names)
        row = np.empty((1, len(self.names)))
        for j, name in enumerate(self.names):
            value = params[name]
            low, high = self.bounds[name]
            try:
                x = float(value)
            except (TypeError, ValueError):
                raise ParamsError(name, value, low, high) from None
            if not (math.isfinite(x) and low <= x <= high):
                raise ParamsError(name, value, low, high)
            row[0, j] = x
        return row


def check_distribution(model: str, distribution: str | None) -> str:
    """The distribution a zoo model runs: `DEFAULT_DISTRIBUTION` if None."""
    if distribution is None:
        return DEFAULT_DISTRIBUTION
    if distribution not in DISTRIBUTIONS:
        raise ModelError(f"distribution={distribution!r} is not one of {DISTRIBUTIONS} "
                         f"(model {model!r})")
    return distribution


_MICROFACET = (
    "Cook & Torrance 1982, ACM TOG 1(1):7-24 (microfacet reflection); the form "
    "f = F G D / (4 cos θi cos θr) of Walter et al. 2007, 'Microfacet models for refraction "
    "through rough surfaces', EGSR, Eq. 20, with Beckmann D (Eq. 25) and Smith G1 (Eq. 27) "
    "or GGX D (Eq. 33) and G1 (Eq. 34), separable G = G1(ωi) G1(ωr); polarised Fresnel "
    "Mueller matrix of n + ik (Born & Wolf, Principles of Optics, §1.5.2, §13.2) rotated "
    "into the s/p frames of docs/frames.md"
)
_MITSUBA = "mitsuba-renderer/mitsuba3 v3.9.1"
_CONDUCTOR_BOUNDS = {"n": (0.05, 4.0), "k": (0.0, 10.0), "alpha": (0.01, 1.0)}
_CONDUCTOR_TYPICAL = {"n": (0.1, 3.0), "k": (1.0, 7.0), "alpha": (0.05, 0.5)}
_CONDUCTOR_UNITS = {"n": "1", "k": "1", "alpha": "1"}

ZOO: dict[str, ZooSpec] = {
    "roughconductor": ZooSpec(
        name="roughconductor",
        names=("n", "k", "alpha"),
        bounds=_CONDUCTOR_BOUNDS,
        typical=_CONDUCTOR_TYPICAL,
        units=_CONDUCTOR_UNITS,
        squared=("k",),  # Rs, Rp are even in k
        citation=(f"Rough conductor (Torrance-Sparrow / Cook-Torrance): {_MICROFACET}. "
                  f"Matches {_MITSUBA} src/bsdfs/roughconductor.cpp, "
                  "include/mitsuba/render/microfacet.h, mueller.h (specular_reflection)."),
        diffuse="none",
        internal={"n": "n", "k": "k", "alpha": "alpha", "ks": 1.0, "kd": 0.0},
    ),
    "priest-meier": ZooSpec(
        name="priest-meier",
        names=("n", "k", "alpha", "kd"),
        bounds={**_CONDUCTOR_BOUNDS, "kd": (0.0, 1.0)},
        typical={**_CONDUCTOR_TYPICAL, "kd": (0.0, 0.3)},
        units={**_CONDUCTOR_UNITS, "kd": "1"},
        squared=("k",),
        citation=("Priest & Meier 2002, 'Polarimetric microfacet scattering theory with "
                  "applications to absorptive and reflective surfaces', Opt. Eng. 41(5):"
                  "988-993: a polarised microfacet specular term plus an ideal depolarising "
                  f"diffuse term, here kd/π · diag(1, 0, 0, 0); specular lobe: {_MICROFACET} "
                  "(the roughconductor model)."),
        diffuse="lambert",
        internal={"n": "n", "k": "k", "alpha": "alpha", "ks": 1.0, "kd": "kd"},
    ),
    "pplastic": ZooSpec(
        name="pplastic",
        names=("eta", "alpha", "ks", "kd"),
        bounds={"eta": (1.05, 2.5), "alpha": (0.01, 1.0), "ks": (0.0, 1.0), "kd": (0.0, 1.0)},
        typical={"eta": (1.3, 1.8), "alpha": (0.05, 0.5), "ks": (0.5, 1.0), "kd": (0.05, 0.8)},
        units={"eta": "1", "alpha": "1", "ks": "1", "kd": "1"},
        squared=(),
        citation=("Baek, Jeon, Kim, Jarabo, Gutierrez & Kim 2018, 'Simultaneous acquisition "
                  "of polarimetric SVBRDF and normals', ACM TOG 37(6):268, §4 (polarimetric "
                  "BRDF: rough dielectric specular lobe ks·F^R·D·G/(4 cos θi cos θr) plus a "
                  "depolarised diffuse lobe kd/π between the Fresnel transmission Mueller "
                  f"matrices F^T in and out), as {_MITSUBA} src/bsdfs/pplastic.cpp implements "
                  "it (mueller.h specular_reflection, specular_transmission; fresnel.h); "
                  f"microfacet lobe: {_MICROFACET}."),
        diffuse="transmitted",
        internal={"n": "eta", "k": 0.0, "alpha": "alpha", "ks": "ks", "kd": "kd"},
    ),
}


def spec(model: str) -> ZooSpec:
    try:
        return ZOO[model]
    except KeyError:
        raise ModelError(f"model={model!r} is not one of {('paper', *ZOO)}") from None
