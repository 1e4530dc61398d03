"""Read-only model curves for the plots: DoLP of this model and of the two reference models.

`GET /api/v1/model/dolp` evaluates `pbrdf.dolp` along θr (at fixed θi, φ) or along φ (at fixed
θi, θr) for a Table 1 material, six given parameters (e.g. an inversion's result), or a
material with some of its parameters replaced by given ones, so the
dashboard can overlay Fig. 8 / Fig. 10 curves on measured points. The three models are
`pbrdf.MODEL_VARIANTS` (this_model, reference_1, reference_2), each returned with its name and
`pbrdf.describe(name)`, so a plot always says exactly which reference it drew.

`GET /api/v1/model/selection/{job_id}/dolp` draws the same axes for a finished model
selection: one curve per fitted candidate (each model of the zoo with its distribution, at
its fitted parameters, `pbrdf.dolp(model=…)`), in rank order, for the dashboard's overlay of
every candidate on the measured points. `GET /api/v1/model/zoo` lists the models.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated, Any, Literal

import numpy as np
from fastapi import APIRouter, Depends, Query

import pbrdf
from pbrdf import (
    BOUNDS,
    MATERIAL_LABELS,
    MATERIALS,
    MODEL_VARIANTS,
    PARAM_NAMES,
    Params,
    describe,
    dolp,
)
from service.api.deps import ServicesDep, Viewer
from service.api.ids import JobId
from service.errors import Conflict, NotFound
from service.jobs.model_selection_job import entry_label
from service.model_zoo import PAPER, bounds_of, distributions, model_names, param_names
from service.store import job_repository as jobs_repo
from service.store.job_models import JobKind, JobStatus

router = APIRouter(prefix="/api/v1/model", tags=["model"])

LABELS = {"this_model": "this model", "reference_1": "reference 1", "reference_2": "reference 2"}

MaterialName = Literal[tuple(MATERIALS)]  # type: ignore[valid-type]
Zenith = Annotated[float, Query(ge=0.0, lt=90.0, description="degrees, 0 ≤ θ < 90")]


@dataclass(frozen=True)
class CurveAxis:
    """The x axis of a curve (the query parameters both curve routes take): along θr at
    θi, φ, or along φ at θi, θr."""

    theta_i: Zenith
    vary: Annotated[Literal["theta_r", "phi"], Query(description="the axis along x")] = "theta_r"
    theta_r: Annotated[float, Query(ge=0.0, lt=90.0, description="θr (°) when vary=phi")] = 50.0
    phi: Annotated[float, Query(ge=0.0, le=360.0, description="φ (°) when vary=theta_r")] = 180.0
    theta_r_max: Annotated[float, Query(gt=0.0, lt=90.0, description="end of the θr axis")] = 60.0
    points: Annotated[int, Query(ge=2, le=721, description="samples along x")] = 121

    def geometry(self) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """x, and the geometry (θi, θr, φ) at each x."""
        if self.vary == "theta_r":
            x = np.linspace(0.0, self.theta_r_max, self.points)
            return x, (np.full_like(x, self.theta_i), x, np.full_like(x, self.phi))
        x = np.linspace(0.0, 360.0, self.points)
        return x, (np.full_like(x, self.theta_i), np.full_like(x, self.theta_r), x)

    def header(self) -> dict[str, Any]:
        """The axis as a response states it (the fixed angle the curve does not vary)."""
        return {"vary": self.vary, "theta_i": self.theta_i,
                "theta_r": self.theta_r if self.vary == "phi" else None,
                "phi": self.phi if self.vary == "theta_r" else None}


def _bounded(name: str) -> Any:
    low, high = BOUNDS[name]
    return Query(ge=low, le=high, description=f"model parameter {name}, {low} … {high}")


def _params(material: str | None, given: dict[str, float | None]) -> tuple[Params, str]:
    """The material's Table 1 parameters (default polypropylene), each given one replacing
    its value: all six given is a parameter set of its own."""
    present = {k: v for k, v in given.items() if v is not None}
    if len(present) == len(PARAM_NAMES):
        return Params(**present), "given parameters"
    name = material or "polypropylene"
    base = MATERIALS[name]
    source = f"material {name} (Table 1)"
    if not present:
        return base, source
    return base.replace(**present), f"{source} with {', '.join(sorted(present))} given"


def _json_floats(values: np.ndarray) -> list[float | None]:
    # JSON has no NaN: undefined DoLP (F00 = 0) becomes null
    return [float(v) if math.isfinite(v) else None for v in np.asarray(values, dtype=float)]


@router.get("/dolp", summary="DoLP curves of this model and the two reference models")
def model_dolp(
    axis: Annotated[CurveAxis, Depends()],
    _: Viewer,
    material: Annotated[MaterialName | None, Query(description="Table 1 material")] = None,
    n: Annotated[float | None, _bounded("n")] = None,
    k: Annotated[float | None, _bounded("k")] = None,
    sigma: Annotated[float | None, _bounded("sigma")] = None,
    c: Annotated[float | None, _bounded("c")] = None,
    rho0: Annotated[float | None, _bounded("rho0")] = None,
    r_inf: Annotated[float | None, _bounded("r_inf")] = None,
) -> dict[str, Any]:
    params, source = _params(material, {"n": n, "k": k, "sigma": sigma, "c": c,
                                         "rho0": rho0, "r_inf": r_inf})
    x, geometry = axis.geometry()
    curves = []
    for name, variant in MODEL_VARIANTS.items():
        values = dolp(*geometry, params, **variant.options())
        curves.append({
            "model": name, "label": LABELS.get(name, name), "description": describe(name),
            "shadowing": variant.shadowing, "terms": list(variant.terms),
            "dolp": _json_floats(values),
        })
    return {
        **axis.header(),
        "x": _json_floats(x),
        "params": params.as_dict(),
        "source": source,
        "curves": curves,
    }


class SelectionNotDone(Conflict):
    """Curves of a model selection that has not finished (or failed): nothing to draw."""


def _finished_selection(services: Any, job_id: int) -> dict[str, Any]:
    with services.db.sessions() as session:
        job = jobs_repo.get_job(session, job_id)
        if job.kind != JobKind.model_selection:
            raise NotFound("model selection", job_id,
                           f"inversion job {job_id} is an inversion, not a model selection")
        if job.status != JobStatus.done or not isinstance(job.result, dict):
            raise SelectionNotDone(f"model selection {job_id} is {job.status.value}: its "
                                   "curves come when it is done")
        return job.result


@router.get("/selection/{job_id}/dolp",
            summary="DoLP curves of every candidate of a finished model selection")
def selection_dolp(
    job_id: JobId,
    _: Viewer,
    services: ServicesDep,
    axis: Annotated[CurveAxis, Depends()],
) -> dict[str, Any]:
    """Each candidate at its fitted parameters, best first; 404 for a job that is not a
    model selection, 409 while it has no result."""
    result = _finished_selection(services, job_id)
    x, geometry = axis.geometry()
    curves = []
    for entry in sorted(result.get("models") or (), key=lambda e: e.get("rank") or 0):
        model, distribution = str(entry["model"]), entry.get("distribution")
        fitted = {name: float(v) for name, v in (entry.get("params") or {}).items()}
        values: Any = Params(**fitted) if model == PAPER else fitted
        curves.append({
            "model": model, "distribution": distribution, "label": entry_label(entry),
            "rank": entry.get("rank"), "params": fitted,
            "dolp": _json_floats(pbrdf.dolp(*geometry, values, model=model,
                                            distribution=distribution)),
        })
    return {
        "job_id": job_id, **axis.header(), "x": _json_floats(x),
        "best": result.get("best"), "curves": curves,
    }


@router.get("/zoo", summary="the models of the zoo: parameters, bounds, distributions")
def model_zoo(_: Viewer) -> dict[str, Any]:
    items = []
    for name in model_names():
        model = pbrdf.MODELS[name]
        items.append({
            "name": name, "param_names": list(param_names(name)),
            "bounds": {p: list(b) for p, b in bounds_of(name).items()},
            "distributions": list(distributions(name)),
            "units": dict(getattr(model, "units", {}) or {}),
            "citation": getattr(model, "citation", None),
        })
    return {"items": items}


@router.get("/materials", summary="the Table 1 materials and the parameter bounds")
def model_materials(_: Viewer) -> dict[str, Any]:
    return {
        "items": [{"name": name, "label": MATERIAL_LABELS.get(name, name),
                   "params": p.as_dict()} for name, p in MATERIALS.items()],
        "bounds": {name: list(BOUNDS[name]) for name in PARAM_NAMES},
        "param_names": list(PARAM_NAMES),
    }
