"""The JSON export documents: a scan, an imported dataset, an inversion job, each whole.

Each names its format and version first (`gonio-*-export/1`) so a reader can tell them apart
and what changed; `service.api.tables.json_download` writes them as strict JSON.
"""

from __future__ import annotations

from typing import Any

from sqlalchemy.orm import Session

from service.datasets import repository as datasets_repo
from service.store import job_repository as jobs_repo
from service.store import scan_repository as scans_repo
from service.timestamps import iso_utc


def stokes_records(session: Session, scan_id: int) -> list[dict[str, Any]]:
    return [r.as_dict() for r in scans_repo.stokes_rows(session, scan_id)]


def capture_records(session: Session, scan_id: int) -> list[dict[str, Any]]:
    return [c.as_dict() for c in scans_repo.captures_of(session, scan_id)]


def scan(session: Session, scan_id: int) -> dict[str, Any]:
    """Record, plan, rig snapshot, calibration, Stokes points and captures (404 first)."""
    found = scans_repo.get_scan(session, scan_id)
    return {
        "format": "gonio-scan-export/1",
        "scan": {
            "id": found.id, "rig_id": found.rig_id, "status": found.status.value,
            "reason": found.reason, "preset": found.preset,
            "sample": {"name": found.sample.name, "material": found.sample.material},
            "created_by": found.created_by,
            "created_at": found.created_at,
            "started_at": found.started_at,
            "finished_at": found.finished_at,
            "plan": found.plan, "rig_config": found.rig_config,
            "calibration": found.calibration,
        },
        "stokes": stokes_records(session, scan_id),
        "captures": capture_records(session, scan_id),
    }


def dataset(session: Session, dataset_id: int) -> dict[str, Any]:
    """Record, summary and rows of an imported dataset (404 first)."""
    found = datasets_repo.get_dataset(session, dataset_id)
    return {
        "format": "gonio-dataset-export/1",
        "dataset": {
            "id": found.id, "name": found.name, "source": found.source,
            "row_count": found.row_count, "created_by": found.created_by,
            "created_at": iso_utc(found.created_at),
            "summary": datasets_repo.summary(session, dataset_id),
        },
        "rows": datasets_repo.row_records(session, dataset_id),
    }


def inversion(session: Session, job_id: int) -> dict[str, Any]:
    """A job's result with the settings and code version that produced it (404 first)."""
    job = jobs_repo.get_job(session, job_id)
    return {
        "format": "gonio-inversion-export/1",
        "job_id": job.id, "scan_id": job.scan_id, "dataset_id": job.dataset_id,
        "status": job.status.value,
        "error": job.error, "settings": job.settings, "code_version": job.code_version,
        "created_by": job.created_by,
        "created_at": job.created_at,
        "finished_at": job.finished_at,
        "result": job.result,
    }
