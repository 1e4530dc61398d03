"""The one serialiser of the scan tables and exports: strict JSON and lossless CSV.

JSON is strict (no bare `NaN` or `Infinity`, which JSON does not have): a non-finite number
is `null`, as pydantic writes it. Numbers are otherwise lossless: JSON's shortest round-trip
form, `repr` of the double in CSV, so a file read back gives the stored values exactly; an
empty CSV cell is a missing value. Times are ISO 8601 UTC.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Iterable, Mapping
from datetime import datetime
from typing import Annotated, Any, Literal

from fastapi import Query, Response

from service.timestamps import iso_utc


def plain(value: Any) -> Any:
    """`value` with non-finite floats as None and times as ISO strings, recursively."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, datetime):
        return iso_utc(value)
    if isinstance(value, Mapping):
        return {k: plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [plain(v) for v in value]
    return value


def strict_json(value: Any) -> bytes:
    return json.dumps(plain(value), allow_nan=False).encode()


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, datetime):
        return iso_utc(value) or ""
    return str(value)


def csv_table(columns: tuple[str, ...], records: Iterable[Mapping[str, Any]]) -> bytes:
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(columns)
    for record in records:
        writer.writerow(_cell(record[c]) for c in columns)
    return buffer.getvalue().encode()


def download(body: bytes, media_type: str, filename: str) -> Response:
    """A response a browser saves as `filename`."""
    return Response(
        body, media_type=media_type,
        headers={"Content-Disposition": f'attachment; filename="{filename}"'},
    )


def json_download(document: Any, stem: str) -> Response:
    """`document` as strict JSON, saved as `{stem}.json`."""
    return download(strict_json(document), "application/json", f"{stem}.json")


def download_responses(*media_types: str) -> dict[int | str, dict[str, Any]]:
    """The OpenAPI `responses` of a download route answering one of `media_types`."""
    return {200: {"content": {media_type: {} for media_type in media_types}}}


# The `format` query of a table export.
Format = Annotated[Literal["csv", "json"], Query(description="csv (default) or json")]


def table_download(columns: tuple[str, ...], records: list[dict[str, Any]], fmt: str,
                   stem: str) -> Response:
    """A table as a file to save: `stem`.csv (`columns` in order) or `stem`.json."""
    if fmt == "csv":
        return download(csv_table(columns, records), "text/csv", f"{stem}.csv")
    return json_download(records, stem)
