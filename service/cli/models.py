"""`gonio models SCAN` / `gonio models --dataset ID`: which pBRDF model do the data support?

Starts a model-selection job (`POST …/model-selection`: each model of the zoo named, with
each of its microfacet distributions, fitted to the same points and ranked by BIC and by
cross-validated error) and prints its id; with `--wait` it prints the ranked table on a
terminal (model, distribution, χ²/dof, AIC, BIC, CV errors, rank, then the verdict) and the
whole job as JSON for a pipe, a file or `--format json`. Exit codes as `gonio invert`: 0
done, 5 refused (unknown model, too few points), 6 the job failed or was cancelled, 10 the
wait ran out.
"""

from __future__ import annotations

import argparse
from collections.abc import Mapping
from typing import Any

from service.cli.arguments import given
from service.cli.client import (
    EXIT_CODES_HELP,
    ClientError,
    ExitCode,
    ServiceClient,
    connection_parent,
    data_path,
    load_plan,
    print_job,
    queue_job,
    run,
    say_job_end,
    wait_options,
)

COLUMNS = ("rank", "model", "distribution", "χ²/dof", "AIC", "BIC", "CV rmse DoLP",
           "CV rmse BRDF")


def _g(value: Any) -> str:
    return f"{value:.4g}" if isinstance(value, int | float) else "—"


def rows_of(result: Mapping[str, Any]) -> list[tuple[str, ...]]:
    """One row per fitted candidate, best first (the stored rank order)."""
    rows = []
    for entry in sorted(result.get("models") or (), key=lambda e: e.get("rank") or 0):
        fit, cv = entry.get("fit") or {}, entry.get("cv") or {}
        rows.append((str(entry.get("rank")), str(entry.get("model")),
                     str(entry.get("distribution") or "—"), _g(fit.get("chi2_dof")),
                     _g(entry.get("aic")), _g(entry.get("bic")), _g(cv.get("rmse_dolp")),
                     _g(cv.get("rmse_brdf_rel"))))
    return rows


def render_table(job: Mapping[str, Any]) -> str:
    """The ranked candidates, then the best by each criterion and the verdict."""
    result = job.get("result")
    head = f"model selection {job.get('id')} {job.get('status')}"
    if not isinstance(result, Mapping):
        return f"{head}\n{job.get('error') or 'no result'}"
    points = result.get("points") or {}
    if points:
        head += f": {points.get('count')} points at {_g(points.get('wavelength_nm'))} nm"
    rows = [COLUMNS, *rows_of(result)]
    widths = [max(len(row[i]) for row in rows) for i in range(len(COLUMNS))]
    lines = [head, ""]
    lines += ["  ".join(cell.ljust(w) for cell, w in zip(row, widths, strict=True)).rstrip()
              for row in rows]
    best_by = result.get("best_by") or {}
    lines += ["", f"best: {result.get('best')} (by BIC {best_by.get('bic')}, "
              f"by cross-validation {best_by.get('cv')})", f"verdict: {result.get('verdict')}"]
    return "\n".join(lines)


def cmd_models(client: ServiceClient, args: argparse.Namespace) -> ExitCode:
    body: dict[str, Any] = load_plan(args.options) if args.options else {}
    if args.models is not None:
        names = [name.strip() for name in args.models.split(",") if name.strip()]
        if not names:
            raise ClientError(ExitCode.usage, "--models: name at least one model")
        body["models"] = names
    if args.joint:
        body["mode"] = "joint"
    body.update(given(args, seed="seed", wavelength_nm="wavelength"))
    queued = queue_job(client, data_path(args, "/model-selection"), body, args,
                       "model selection")
    if queued is None:
        return ExitCode.ok
    code, job = queued
    verdict = (job.get("result") or {}).get("verdict")
    print_job(job, args, f"verdict: {verdict}" if verdict else None, render_table)
    say_job_end(code, job, args, "model selection")
    return code


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "models", help="compare the pBRDF models on a stored scan (or a dataset): ranked "
        "by BIC and cross-validation", description=__doc__,
        parents=[connection_parent(), wait_options()], epilog=EXIT_CODES_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("scan", nargs="?", default=None, help="scan id")
    p.add_argument("--dataset", default=None, metavar="ID",
                   help="an imported dataset (gonio dataset import) instead of a scan")
    p.add_argument("--models", default=None, metavar="A,B",
                   help="the models compared, comma-separated (default: all of the zoo)")
    p.add_argument("--joint", action="store_true",
                   help="fit DoLP and BRDF jointly (a calibrated scan, or a dataset with brdf)")
    p.add_argument("--wavelength", type=float, default=None, metavar="NM",
                   help="the wavelength compared at, when the data has several")
    p.add_argument("--seed", type=int, default=None, help="seed of the fits and the folds")
    p.add_argument("--options", default=None,
                   help="YAML/JSON file with the request body (points, folds, GA settings)")
    p.add_argument("--wait", action="store_true", help="wait for the ranking and print it")
    p.add_argument("--format", choices=("table", "json"), default=None,
                   help="with --wait: the ranked table or the whole job as JSON (default: a "
                   "table on a terminal, JSON when piped or redirected)")
    p.set_defaults(func=run, command_func=cmd_models)
