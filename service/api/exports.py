"""Exports: a scan's Stokes points and captures as CSV or JSON, the whole scan as one JSON
document or one NeXus/HDF5 file (`service.exports.nexus`, with its raw frames on request),
an inversion result as JSON.

Written by `service.api.tables` (the serialiser the scan routes use too): lossless numbers,
strict JSON (a non-finite value is null), the column lists of `service.store.records`.
Each response names a file (`Content-Disposition`) so a browser saves it.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Annotated, Literal

from fastapi import APIRouter, Query, Response
from fastapi.responses import FileResponse
from sqlalchemy.orm import Session
from starlette.background import BackgroundTask

from service.api.deps import ServicesDep, SessionDep, Viewer
from service.api.ids import JobId, ScanId
from service.api.tables import (
    Format,
    download_responses,
    json_download,
    table_download,
)
from service.errors import InvalidInput
from service.exports import documents
from service.exports.nexus import write_scan
from service.exports.scan_source import scan_for_export
from service.jobs.inversion_job import code_version
from service.store import scan_repository as repo
from service.store.records import CAPTURE_COLUMNS, STOKES_COLUMNS

router = APIRouter(prefix="/api/v1/exports", tags=["exports"])

ScanFormat = Annotated[Literal["json", "nexus"], Query(
    description="json (default): one JSON document; nexus: one NeXus/HDF5 file (.nxs)")]
NEXUS_TYPE = "application/x-hdf5"

@router.get("/scans/{scan_id}/stokes", response_class=Response,
            responses=download_responses("text/csv", "application/json"))
def export_stokes(scan_id: ScanId, session: SessionDep, _who: Viewer, format: Format = "csv"
                  ) -> Response:
    """One row per measured geometry: angles (deg), λ (nm), S0, S1, S2, DoLP, AoP (deg),
    their standard errors, BRDF (sr⁻¹) when calibrated."""
    repo.get_scan(session, scan_id)
    return table_download(STOKES_COLUMNS, documents.stokes_records(session, scan_id), format,
                  f"scan-{scan_id}-stokes")


@router.get("/scans/{scan_id}/captures", response_class=Response,
            responses=download_responses("text/csv", "application/json"))
def export_captures(scan_id: ScanId, session: SessionDep, _who: Viewer, format: Format = "csv"
                    ) -> Response:
    """One row per capture (analyzer angle × repeat at a geometry): ROI statistics in
    counts, dark level, exposure (µs), gain (dB), time, frame file."""
    repo.get_scan(session, scan_id)
    return table_download(CAPTURE_COLUMNS, documents.capture_records(session, scan_id), format,
                  f"scan-{scan_id}-captures")


@router.get("/scans/{scan_id}", response_class=Response,
            responses=download_responses("application/json", NEXUS_TYPE))
def export_scan(
    scan_id: ScanId, session: SessionDep, services: ServicesDep, _who: Viewer,
    format: ScanFormat = "json",
    frames: Annotated[bool, Query(description="nexus: also the raw 16-bit frames (409 when "
                                  "the scan kept none)")] = False,
) -> Response:
    """The whole scan as one JSON document (record, plan, rig snapshot, calibration, Stokes
    points, captures) or, with ``format=nexus``, as one NeXus file: NXsample, NXinstrument
    (each device's configuration), NXdata of the Stokes table and the captures (and the
    frames with ``frames=true``), an NXprocess per inversion of the scan."""
    if format == "nexus":
        return _nexus(scan_id, session, services, frames=frames)
    if frames:
        raise InvalidInput(["query", "frames"], "frames=true needs format=nexus (the JSON "
                           "document names each capture's frame file)")
    return json_download(documents.scan(session, scan_id), f"scan-{scan_id}")


def _nexus(scan_id: int, session: Session, services: ServicesDep, *, frames: bool
           ) -> Response:
    data_dir = Path(services.running().settings.data_dir) if frames else None
    scan = scan_for_export(session, scan_id, frames_from=data_dir)
    handle, name = tempfile.mkstemp(suffix=".nxs")
    os.close(handle)
    path = Path(name)
    try:
        write_scan(path, scan, creator=f"gonio {code_version()}",
                   file_name=f"scan-{scan_id}.nxs")
    except BaseException:
        path.unlink(missing_ok=True)
        raise
    return FileResponse(path, media_type=NEXUS_TYPE, filename=f"scan-{scan_id}.nxs",
                        background=BackgroundTask(path.unlink, missing_ok=True))


@router.get("/inversions/{job_id}", response_class=Response,
            responses=download_responses("application/json"))
def export_inversion(job_id: JobId, session: SessionDep, _who: Viewer) -> Response:
    """An inversion job's result with the settings and code version that produced it."""
    return json_download(documents.inversion(session, job_id), f"inversion-{job_id}")
