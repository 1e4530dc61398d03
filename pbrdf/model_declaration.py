"""What a model declares about its parameters: the part the inversion core's `FitModel`
and the zoo's catalog entries (`pbrdf.zoo.catalog.ZooSpec`) share, so a model's parameters
are written once and each later stage adds only what it needs."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import Any


@dataclass(frozen=True, kw_only=True)
class ModelDeclaration:
    name: str
    #: Parameter names in vector order.
    names: tuple[str, ...]
    #: Physical bounds: the search box, and the limits `bounds=` may narrow.
    bounds: Mapping[str, tuple[float, float]]
    #: Where measured materials lie (descriptions, synthetic draws, starting guesses).
    typical: Mapping[str, tuple[float, float]]
    #: Parameters the outputs are even in: the polish moves them in their square.
    squared: tuple[str, ...] = ()
    #: Unit of each parameter ("1": dimensionless).
    units: Mapping[str, str] = field(default_factory=dict)
    #: Where the model's equations come from (paper, section, equations; source files).
    citation: str = ""

    def declared(self) -> dict[str, Any]:
        """This spec's `ModelDeclaration` fields, to build the next stage's type from."""
        return {f.name: getattr(self, f.name) for f in fields(ModelDeclaration)}
