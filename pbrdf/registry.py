"""`MODELS`: every forward model the package offers, by name, as `FitModel`s.

"paper" is the paper's six-parameter pBRDF (`pbrdf.fit_model.PBRDF`); the others are the
zoo (`pbrdf.zoo`, docs/models.md): "roughconductor", "priest-meier", "pplastic".
"""

from __future__ import annotations

from pbrdf.fit_model import PBRDF, FitModel
from pbrdf.microfacet import DISTRIBUTIONS
from pbrdf.zoo.calls import OPTIONS, forward_for
from pbrdf.zoo.catalog import ZOO, ModelError


def _zoo_model(name: str) -> FitModel:
    return FitModel(**ZOO[name].declared(), forward=forward_for(name),
                    distributions=DISTRIBUTIONS, options=dict(OPTIONS))


MODELS: dict[str, FitModel] = {"paper": PBRDF, **{name: _zoo_model(name) for name in ZOO}}


def model(name: str) -> FitModel:
    """`MODELS[name]`, or a `ModelError` naming the models there are."""
    try:
        return MODELS[name]
    except KeyError:
        raise ModelError(f"model={name!r} is not one of {tuple(MODELS)}") from None
