"""Exports of an imported dataset, like a scan's: its rows as CSV or JSON, the whole dataset
as one JSON document. Numbers are written losslessly (`service.api.exports.to_csv`); an empty
CSV cell is a missing value, and the CSV imports back as it is."""

from __future__ import annotations

from fastapi import APIRouter, Response

from service.api.deps import SessionDep, Viewer
from service.api.ids import DatasetId
from service.api.tables import (
    Format,
    download_responses,
    json_download,
    table_download,
)
from service.datasets import repository as repo
from service.datasets.rows import COLUMNS
from service.exports import documents

router = APIRouter(prefix="/api/v1/exports", tags=["exports"])

ROW_FIELDS = ("row_index", *COLUMNS)


@router.get("/datasets/{dataset_id}/rows", response_class=Response,
            responses=download_responses("text/csv", "application/json"))
def export_rows(dataset_id: DatasetId, session: SessionDep, _who: Viewer, format: Format = "csv"
                ) -> Response:
    """One line per imported row: row_index, angles (deg), λ (nm), DoLP, BRDF (sr⁻¹) and
    their sigmas, as imported."""
    repo.get_dataset(session, dataset_id)  # 404 before any row is read
    return table_download(ROW_FIELDS, repo.row_records(session, dataset_id), format,
                          f"dataset-{dataset_id}-rows")


@router.get("/datasets/{dataset_id}", response_class=Response,
            responses=download_responses("application/json"))
def export_dataset(dataset_id: DatasetId, session: SessionDep, _who: Viewer) -> Response:
    """The whole dataset as one JSON document: record, summary, rows."""
    return json_download(documents.dataset(session, dataset_id), f"dataset-{dataset_id}")
