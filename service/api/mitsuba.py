"""The fitted material in Mitsuba 3's terms: `GET /api/v1/inversions/{id}/mitsuba` (a BSDF
dictionary) and `GET /api/v1/inversions/{id}/pbsdf` (the model tabulated as a ``.pbsdf``).

The dictionary is what `mitsuba.load_dict` takes (``mi.load_dict(requests.get(...).json())``),
or the ``bsdf`` of a shape in a scene dictionary (`service.exports.mitsuba_material`,
`pbrdf.mitsuba_scene`); the ``.pbsdf`` renders with Mitsuba's ``measured_polarized`` plugin,
for any model, the paper's too (`service.exports.pbsdf_material`, `pbrdf.pbsdf`).
"""

from __future__ import annotations

import asyncio
from typing import Annotated, Any

from fastapi import APIRouter, Query, Response

from service.api.deps import ServicesDep, Viewer
from service.api.ids import JobId
from service.api.inversions import load_job
from service.api.tables import download, download_responses
from service.exports.mitsuba_material import mitsuba_material
from service.exports.pbsdf_material import fitted_pbsdf

router = APIRouter(prefix="/api/v1", tags=["inversions"])

WavelengthPick = Annotated[float | None, Query(
    gt=0, le=100_000, description="A spectral fit: this wavelength's parameters only "
    "(default: all)")]


@router.get("/inversions/{job_id}/mitsuba", response_model=dict[str, Any])
async def inversion_as_mitsuba(
    job_id: JobId, services: ServicesDep, _who: Viewer,
    wavelength_nm: WavelengthPick = None,
) -> Any:
    """The fitted material as a Mitsuba BSDF dictionary: `roughconductor` (eta, k, alpha,
    distribution), `pplastic` (int_ior, ext_ior = 1, specular and diffuse reflectance, alpha,
    distribution) or, for priest-meier, a `blendbsdf` of the two lobes. 409 when the job is not
    done or its model has no Mitsuba plugin (the paper's)."""
    job = await asyncio.to_thread(load_job, services, job_id)
    return mitsuba_material(job, wavelength_nm)


@router.get("/inversions/{job_id}/pbsdf", response_class=Response,
            responses=download_responses("application/octet-stream"))
async def inversion_as_pbsdf(
    job_id: JobId, services: ServicesDep, _who: Viewer,
    theta_steps: Annotated[int, Query(ge=2, le=91, description="Grid steps of θh and θd "
                                      "over [0°, 90°]")] = 31,
    phi_d_steps: Annotated[int, Query(ge=2, le=361, description="Grid steps of φd over "
                                      "[−180°, 180°]")] = 49,
    wavelength_nm: WavelengthPick = None,
) -> Response:
    """The fitted model, any model, tabulated as a Mitsuba `.pbsdf` file for its
    `measured_polarized` plugin: Mueller matrices on a Rusinkiewicz grid at 450–650 nm
    (a one-wavelength fit is the same at all five). 409 when the job is not done."""
    job = await asyncio.to_thread(load_job, services, job_id)
    data = await asyncio.to_thread(fitted_pbsdf, job, theta_steps=theta_steps,
                                   phi_d_steps=phi_d_steps, wavelength_nm=wavelength_nm)
    return download(data, "application/octet-stream", f"inversion-{job_id}.pbsdf")
