"""What the inversion core needs of a model: its parameter vector and its forward function.

A model plugs into the core (`pbrdf.fit_core`, `pbrdf.inversion`, `pbrdf.spectral`) by one
`FitModel`: parameter names in vector order, physical bounds (the search box and the
limits `bounds=` may narrow), a typical range (where measured materials lie, for
descriptions and starting guesses; the search still covers the whole box), the parameters
the polish should move in their square (outputs even in them), and a forward function that,
given the geometry and the model's options, returns the batched evaluator
``population (M, p) → {"dolp": (M, N), "brdf": (M, N)}`` (DoLP and F00 in sr⁻¹).

`PBRDF` is the paper's six-parameter model (`pbrdf.model`, evaluated by `pbrdf.Geometry`);
`pbrdf.MODELS` (`pbrdf.registry`) holds it as "paper" beside the zoo models.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pbrdf.batch import Geometry
from pbrdf.materials import MATERIALS
from pbrdf.model import TERMS
from pbrdf.model_declaration import ModelDeclaration
from pbrdf.params import BOUNDS, PARAM_NAMES

#: A batched forward model on fixed geometry: (M, p) parameter rows → observable → (M, N).
Forward = Callable[[np.ndarray], dict[str, np.ndarray]]
#: What the core observes; every model of this package predicts both.
OBSERVABLES: tuple[str, ...] = ("dolp", "brdf")


@dataclass(frozen=True, kw_only=True)
class FitModel(ModelDeclaration):
    """A model's description for the inversion core (see the module doc)."""

    # (theta_i, theta_r, phi in degrees, model options) → the batched evaluator there.
    forward: Callable[[np.ndarray, np.ndarray, np.ndarray, Mapping[str, Any]], Forward]
    #: Microfacet distributions the model offers (option "distribution"); () if none.
    distributions: tuple[str, ...] = ()
    #: The options `forward` takes, with their defaults.
    options: Mapping[str, Any] = field(default_factory=dict)

    @property
    def param_names(self) -> tuple[str, ...]:
        """Alias of `names`."""
        return self.names

    def box(self, bounds: Mapping[str, tuple[float, float]]) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) arrays in vector order from per-name bounds."""
        return (np.array([bounds[n][0] for n in self.names]),
                np.array([bounds[n][1] for n in self.names]))


def _pbrdf_forward(theta_i: np.ndarray, theta_r: np.ndarray, phi: np.ndarray,
                   options: Mapping[str, Any]) -> Forward:
    geometry = Geometry(theta_i, theta_r, phi)
    shadowing = options.get("shadowing", "improved_blinn")
    terms = options.get("terms", TERMS)

    def evaluate(population: np.ndarray) -> dict[str, np.ndarray]:
        result = geometry.evaluate(population, shadowing=shadowing, terms=terms)
        return {"dolp": np.asarray(result.dolp), "brdf": np.asarray(result.f00)}

    return evaluate


def _hull(values: list[dict[str, float]], names: tuple[str, ...]) -> dict[str, tuple[float, float]]:
    return {n: (min(v[n] for v in values), max(v[n] for v in values)) for n in names}


PBRDF = FitModel(
    name="paper",
    names=PARAM_NAMES,
    bounds=BOUNDS,
    # The span of the paper's Table 1 materials.
    typical=_hull([p.as_dict() for p in MATERIALS.values()], PARAM_NAMES),
    # |rs|², |rp|² and Ri are even in k: near k = 0 the residuals are linear in k², flat in k.
    squared=("k",),
    forward=_pbrdf_forward,
    units=dict.fromkeys(PARAM_NAMES, "1"),
    citation=("The paper's six-parameter pBRDF (../seed/, §2, Eq. 1-12; spec: "
              "pbrdf-model.md): Priest-Germer specular term with the improved Blinn "
              "shadowing (Eq. 3), Minnaert diffuse (Eq. 5), modified Kubelka-Munk volume "
              "term (Eq. 6-7), F = Fs + Fd + Fv (Eq. 8), DoLP (Eq. 10)"),
    options={"shadowing": "improved_blinn", "terms": TERMS},
)
