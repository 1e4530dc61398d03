"""`gonio dataset import FILE.csv|FILE.json|FILE.pbsdf [--name N]`: upload measurements from
elsewhere.

A CSV file is sent as it is (`Content-Type: text/csv`, the service checks every row); a JSON
file holds either the whole body (``{"name", "source"?, "rows"}``) or just the list of rows;
a Mitsuba measured polarised BSDF (``.pbsdf``) is sent as bytes with ``?format=pbsdf`` and
the service converts its cells to rows (docs/frames.md, "Mitsuba's measured pBSDF").
The name defaults to the file's stem. Prints the new dataset's id (stdout); a rejected
upload exits 5 with every bad row and field named.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from service.cli.arguments import given
from service.cli.client import (
    API,
    EXIT_CODES_HELP,
    ClientError,
    ExitCode,
    ServiceClient,
    connection_parent,
    run,
)


def _json_body(path: Path, text: str, name: str | None, source: str | None) -> dict[str, Any]:
    try:
        document = json.loads(text)
    except ValueError as exc:
        raise ClientError(ExitCode.usage, f"{path} is not valid JSON: {exc}") from exc
    if isinstance(document, list):
        document = {"rows": document}
    if not isinstance(document, dict):
        raise ClientError(ExitCode.usage,
                          f'{path}: expected {{"name", "rows": [...]}} or a list of rows')
    if name is not None or "name" not in document:
        document["name"] = name or path.stem
    if source is not None:
        document["source"] = source
    return document


def cmd_import(client: ServiceClient, args: argparse.Namespace) -> ExitCode:
    path = Path(args.file)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise ClientError(ExitCode.usage, f"cannot read {path}: {exc}") from exc
    suffix = path.suffix.lower()
    params = {"name": args.name or path.stem, **given(args, source="source")}
    if suffix == ".csv":
        response = client.request("POST", f"{API}/datasets", params=params, content=data,
                                  headers={"Content-Type": "text/csv; charset=utf-8"})
    elif suffix == ".pbsdf":
        response = client.request("POST", f"{API}/datasets",
                                  params={**params, "format": "pbsdf"}, content=data,
                                  headers={"Content-Type": "application/octet-stream"})
    elif suffix == ".json":
        body = _json_body(path, data.decode("utf-8-sig"), args.name, args.source)
        # Sent as the file has it: NaN and Infinity stay literals the service refuses by row
        # and field (422, exit 5), where httpx's encoder would refuse the whole file.
        response = client.request("POST", f"{API}/datasets",
                                  content=json.dumps(body, allow_nan=True).encode("utf-8"),
                                  headers={"Content-Type": "application/json"})
    else:
        raise ClientError(ExitCode.usage, f"{path}: expected a .csv, .json or .pbsdf file")
    dataset = response.json()
    print(dataset["id"])
    return ExitCode.ok


def register(sub: argparse._SubParsersAction) -> None:
    fmt = argparse.RawDescriptionHelpFormatter
    dataset = sub.add_parser("dataset", help="import measurements made elsewhere",
                             epilog=EXIT_CODES_HELP, formatter_class=fmt)
    dataset_sub = dataset.add_subparsers(dest="dataset_command", required=True)
    text = "upload a CSV, JSON or Mitsuba .pbsdf file of measurements; prints the dataset id"
    p = dataset_sub.add_parser("import", help=text, description=__doc__,
                               parents=[connection_parent()], epilog=EXIT_CODES_HELP,
                               formatter_class=fmt)
    p.add_argument("file", help="FILE.csv (header of column names), FILE.json or FILE.pbsdf "
                   "(Mitsuba's measured_polarized table)")
    p.add_argument("--name", default=None, help="the dataset's name (default: the file stem)")
    p.add_argument("--source", default=None, help="where the data came from (citation, URL)")
    p.set_defaults(func=run, command_func=cmd_import)
