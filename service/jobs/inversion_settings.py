"""What an inversion request may say: objective, shadowing, point selection, GA settings, seed.

One model for the API body (`POST /api/v1/scans/{id}/inversions`), a plan's
`options.invert_on_complete`, and the settings stored with the job. Kept apart from the job
code so the plan models can use it without importing the job machinery.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, Strict, field_validator

from pbrdf.params import BOUNDS, PARAM_NAMES
from pbrdf.shadowing import SHADOWING_OPTIONS
from service.store.id_range import MAX_ID

# A JSON number: "50" and true are refused, not read as 50 and 1 (an int is a number).
Number = Annotated[float, Strict()]


class InversionSettings(BaseModel):
    """Body of `POST /api/v1/scans/{id}/inversions` (and of a plan's `inversion` option)."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    mode: Literal["dolp", "joint"] = Field(
        "dolp", description="dolp: fit DoLP only (Eq. 11); joint: DoLP and BRDF (F00, needs a "
        "radiometrically calibrated scan)"
    )
    shadowing: str = Field(
        "improved_blinn", description=f"Shadowing function, one of {list(SHADOWING_OPTIONS)}"
    )
    wavelength_nm: Number | None = Field(
        None, description="Fit the points at this wavelength (nm); required when the scan "
        "has more than one"
    )
    theta_i: list[Number] | None = Field(None, description="Only these incidence angles, deg")
    theta_r: list[Number] | None = Field(None, description="Only these detection angles, deg")
    phi: list[Number] | None = Field(None, description="Only these relative azimuths, deg")
    point_ids: list[Annotated[int, Strict(), Field(ge=1, le=MAX_ID)]] | None = Field(
        None, description="Only these planned points"
    )
    weighted: bool = Field(
        True, strict=True,
        description="Weight by the stored standard errors (weighted least squares)",
    )
    population_size: int = Field(32, strict=True, ge=8, le=2000, description="GA population size")
    max_generations: int = Field(30, strict=True, ge=1, le=5000, description="GA generation budget")
    patience: int = Field(
        5, strict=True, ge=1, le=5000,
        description="GA stall rule: stop after this many generations without a 1 % "
        "improvement (set it to max_generations to use the whole budget)"
    )
    seed: int | None = Field(
        None, strict=True, ge=0, lt=2**63,
        description="GA seed; none draws one, stored with the job",
    )
    bounds: dict[str, tuple[Number, Number]] | None = Field(
        None,
        json_schema_extra={
            "propertyNames": {"enum": list(PARAM_NAMES)},
            "properties": {name: {"type": "array", "minItems": 2, "maxItems": 2,
                                  "items": {"type": "number", "minimum": lo, "maximum": hi}}
                           for name, (lo, hi) in BOUNDS.items()},
        },
        description=f"Narrower bounds per parameter ({', '.join(PARAM_NAMES)}), "
        "within the model's own"
    )
    shared: list[str] = Field(
        default_factory=list,
        json_schema_extra={"items": {"type": "string", "enum": list(PARAM_NAMES)},
                           "uniqueItems": True},
        description="With several wavelengths (one job, a result per "
        f"wavelength): parameters fitted jointly across them, from {list(PARAM_NAMES)} "
        "(e.g. [\"sigma\"]: roughness is geometry, not colour); the others per wavelength"
    )
    intervals: Literal["linear", "profile", "bootstrap"] = Field(
        "linear", description="95 % intervals: linearised (fast), profile likelihood, or "
        "parametric bootstrap; parameters at a bound always get a one-sided profile"
    )
    bootstrap_samples: int = Field(
        200, strict=True, ge=20, le=5000, description="Refits of the parametric bootstrap"
    )
    compare: bool = Field(
        True, strict=True, description="Score the paper's two reference models too"
    )
    compare_refit: bool = Field(
        False, strict=True, description="Also refit each reference model (three more inversions)"
    )

    @field_validator("shadowing")
    @classmethod
    def _known_shadowing(cls, value: str) -> str:
        if value not in SHADOWING_OPTIONS:
            raise ValueError(f"shadowing must be one of {list(SHADOWING_OPTIONS)}, not {value!r}")
        return value

    @field_validator("shared")
    @classmethod
    def _known_parameters(cls, value: list[str]) -> list[str]:
        unknown = [name for name in value if name not in PARAM_NAMES]
        if unknown:
            raise ValueError(f"shared: unknown parameter(s) {unknown}; one of {PARAM_NAMES}")
        if len(set(value)) != len(value):
            raise ValueError(f"shared: {value} names a parameter twice")
        return value

    @field_validator("bounds")
    @classmethod
    def _inside_model_bounds(
        cls, value: dict[str, tuple[float, float]] | None
    ) -> dict[str, tuple[float, float]] | None:
        for name, (low, high) in (value or {}).items():
            if name not in BOUNDS:
                raise ValueError(f"bounds: unknown parameter {name!r}; one of {PARAM_NAMES}")
            lo, hi = BOUNDS[name]
            if not lo <= low < high <= hi:
                raise ValueError(f"bounds.{name} must satisfy {lo} ≤ low < high ≤ {hi}")
        return value
