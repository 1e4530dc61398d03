"""`gonio scan|export|invert`: the command line as an HTTP client of a running service.

Made for scripts and cron: the service URL and API key come from `GONIO_URL` and
`GONIO_API_KEY` (or `--url` / `--api-key`), data goes to stdout, messages and the progress
bar to stderr, and the exit code says what happened (the table in `EXIT_CODES_HELP`).
"""

from __future__ import annotations

import argparse
import enum
import json
import sys
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import httpx
import yaml

from service.cli.arguments import given
from service.cli.connection import (
    EnvFileError,
    add_connection_options,
    positive_seconds,
    resolve_connection,
)
from service.cli.progress import ProgressBar
from service.cli.verdict import inversion_verdict
from service.errors import GonioError

API = "/api/v1"


class ExitCode(enum.IntEnum):
    ok = 0  # done; with --wait: the scan completed / the inversion is done
    error = 1  # anything unexpected (a 5xx, a malformed reply)
    usage = 2  # bad arguments or an unreadable plan file (argparse uses 2 as well)
    unreachable = 3  # no connection to the service, or it did not answer in time
    auth = 4  # 401 / 403: missing or wrong API key, or a role too low
    rejected = 5  # 400 / 422: the service refused the plan or request (nothing moved)
    # with --wait: scan failed / aborted / interrupted; job failed / cancelled; or
    # --require-determined found a parameter undetermined or at a bound
    unsuccessful = 6
    paused = 7  # with --wait: the scan was paused (by someone, or by a persistent fault)
    not_found = 8  # 404: no such scan or job
    conflict = 9  # 409: the control lock is held by someone else, or the state forbids it
    timed_out = 10  # with --wait --timeout: still not finished when the time ran out
    interrupted = 130  # Ctrl-C while waiting; the scan itself goes on in the service


EXIT_CODES_HELP = """\
exit codes (scan, export, invert, models):
  0   success; with --wait the scan completed / the inversion is done
  1   unexpected error (server error, malformed reply)
  2   usage: bad arguments or an unreadable plan file
  3   service unreachable (connection refused, DNS, timeout)
  4   authentication: missing or wrong API key (401) or role too low (403)
  5   rejected: the service refused the plan or request (400/422), nothing moved
  6   --wait: the scan ended failed, aborted or interrupted; the job failed or was cancelled;
      invert --require-determined: a required parameter is undetermined or at a bound
  7   --wait: the scan was paused (resume it with `gonio scan resume ID`)
  8   not found (404): no such scan or inversion
  9   conflict (409): the control lock is held by another key, or the scan's state forbids it
  10  --wait --timeout: the time ran out first (the scan goes on)
  130 interrupted by Ctrl-C while waiting (the scan goes on)
environment: GONIO_URL (default http://127.0.0.1:8000), GONIO_API_KEY, or both read from
  --env-file FILE / GONIO_ENV_FILE (KEY=VALUE lines, as systemd's EnvironmentFile)"""

# Contributed to `gonio --help` (service/cli/main.py joins the modules' EPILOG strings).
EPILOG = EXIT_CODES_HELP

SCAN_ENDS = {"completed": ExitCode.ok, "failed": ExitCode.unsuccessful,
             "aborted": ExitCode.unsuccessful, "interrupted": ExitCode.unsuccessful,
             "paused": ExitCode.paused}
JOB_ENDS = {"done": ExitCode.ok, "failed": ExitCode.unsuccessful,
            "cancelled": ExitCode.unsuccessful}


class ClientError(GonioError):
    """A failure with the exit code a script should see."""

    def __init__(self, code: ExitCode, message: str) -> None:
        super().__init__(message)
        self.code = code


def exit_code_for_status(status: int) -> ExitCode:
    if status in (401, 403):
        return ExitCode.auth
    if status in (400, 422):
        return ExitCode.rejected
    if status == 404:
        return ExitCode.not_found
    if status == 409:
        return ExitCode.conflict
    return ExitCode.error


def describe_error(response: httpx.Response) -> str:
    """The service's own words: FastAPI's `detail`, with 422 field locations spelt out."""
    try:
        body = response.json()
    except ValueError:
        return response.text.strip()[:500] or response.reason_phrase
    detail = body.get("detail", body) if isinstance(body, dict) else body
    if isinstance(detail, list):  # pydantic validation errors: [{loc, msg}, ...]
        parts = []
        for item in detail:
            if isinstance(item, dict):
                raw_loc = [x for x in item.get("loc", ()) if x not in ("body", "query", "path")]
                loc = ".".join(str(x) for x in raw_loc)
                msg = str(item.get("msg", item))
                names = [x for x in raw_loc if isinstance(x, str)]
                if names and msg.startswith(names[-1]):  # the message names its field already
                    parts.append(msg)
                else:
                    parts.append(f"{loc}: {msg}" if loc else msg)
            else:
                parts.append(str(item))
        return "; ".join(parts)
    if isinstance(detail, dict):
        return json.dumps(detail)
    return str(detail)


class ServiceClient:
    """A thin synchronous wrapper: one httpx client, errors turned into `ClientError`."""

    def __init__(self, url: str, api_key: str | None, timeout: float = 10.0) -> None:
        headers = {"X-API-Key": api_key} if api_key else {}
        self.url = url.rstrip("/")
        self._http = httpx.Client(base_url=self.url, headers=headers, timeout=timeout)

    def close(self) -> None:
        self._http.close()

    def request(
        self, method: str, path: str, *, body: Any = None, params: Mapping[str, Any] | None = None,
        content: bytes | None = None, headers: Mapping[str, str] | None = None,
    ) -> httpx.Response:
        """JSON ``body``, or raw ``content`` (with its Content-Type in ``headers``)."""
        try:
            response = self._http.request(method, path, json=body, params=params,
                                          content=content, headers=headers)
        except httpx.TransportError as exc:  # refused, DNS, timeouts: the service is not there
            raise ClientError(ExitCode.unreachable, f"cannot reach {self.url}: {exc}") from exc
        if response.status_code >= 400:
            raise ClientError(
                exit_code_for_status(response.status_code),
                f"{method} {path}: HTTP {response.status_code}: {describe_error(response)}",
            )
        return response

    def json(self, method: str, path: str, **kwargs: Any) -> Any:
        response = self.request(method, path, **kwargs)
        try:
            return response.json()
        except ValueError as exc:
            raise ClientError(ExitCode.error, f"{method} {path}: not JSON: {exc}") from exc


# --- reading the service's records -------------------------------------------------------


def scan_progress(scan: Mapping[str, Any]) -> tuple[int, int]:
    """(points stored, points to measure) of a scan record; skipped points do not count."""
    points = scan.get("points")
    if isinstance(points, Mapping):
        done = int(points.get("done", 0) or 0)
        return done, done + int(points.get("pending", 0) or 0)
    return 0, 0


def load_plan(path: str) -> dict[str, Any]:
    """The plan file: YAML (or JSON) holding exactly the body of `POST /api/v1/scans`."""
    try:
        text = sys.stdin.read() if path == "-" else Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise ClientError(ExitCode.usage, f"cannot read plan {path}: {exc}") from exc
    try:
        plan = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ClientError(ExitCode.usage, f"plan {path} is not valid YAML: {exc}") from exc
    if not isinstance(plan, dict):
        raise ClientError(ExitCode.usage, f"plan {path} must be a mapping (the scan body)")
    return plan


def wait_until(
    fetch: Callable[[], Mapping[str, Any]],
    ends: Mapping[str, ExitCode],
    *,
    label: str,
    progress: Callable[[Mapping[str, Any]], tuple[int, int]],
    poll: float,
    timeout: float | None,
    detail: Callable[[Mapping[str, Any]], str] | None = None,
) -> tuple[ExitCode, Mapping[str, Any]]:
    """Poll a record until its status is one of `ends`; draw progress on stderr meanwhile.
    With `detail` the work is a fraction, not a count: the bar shows the percentage and
    what `detail` says instead of `done/total`."""
    bar = ProgressBar(label, counted=detail is None)
    deadline = None if timeout is None else time.monotonic() + timeout
    try:
        while True:
            record = fetch()
            status = str(record.get("status", "?"))
            done, total = progress(record)
            bar.update(done, total, status, detail(record) if detail else "")
            if status in ends:
                return ends[status], record
            if deadline is not None and time.monotonic() >= deadline:
                return ExitCode.timed_out, record
            time.sleep(poll)
    finally:
        bar.close()


def job_progress(job: Mapping[str, Any]) -> tuple[int, int]:
    """Inversion progress as per-mille, whatever form the service reports it in."""
    value = job.get("progress")
    if isinstance(value, Mapping):
        return scan_progress({"progress": value})
    if isinstance(value, int | float):
        fraction = value / 100.0 if value > 1.0 else float(value)
        return round(fraction * 1000), 1000
    return (1000, 1000) if job.get("status") == "done" else (0, 1000)


def job_detail(job: Mapping[str, Any]) -> str:
    """What an inversion is doing, in words: its GA generation and best ΔE so far."""
    generation = job.get("generation")
    if generation is None:
        return "waiting for a worker" if job.get("status") == "queued" else ""
    settings = job.get("settings") or {}
    budget = settings.get("max_generations") if isinstance(settings, Mapping) else None
    text = f"GA generation {generation}" + (f" of at most {budget}" if budget else "")
    best = job.get("best_delta_e")
    if isinstance(best, int | float):
        text += f", best ΔE {best:.4g}"
    return text


# --- commands -----------------------------------------------------------------------------


def print_json(value: Any) -> None:
    print(json.dumps(value, indent=2, sort_keys=True))


def _scan_path(scan_id: str, tail: str = "") -> str:
    return f"{API}/scans/{scan_id}{tail}"


def _wait_scan(client: ServiceClient, scan_id: str, args: argparse.Namespace) -> ExitCode:
    code, scan = wait_until(
        lambda: client.json("GET", _scan_path(scan_id)),
        SCAN_ENDS,
        label=f"scan {scan_id}",
        progress=scan_progress,
        poll=args.poll,
        timeout=args.timeout,
    )
    status = scan.get("status")
    reason = scan.get("reason")
    if code is ExitCode.timed_out:
        print(f"gonio: scan {scan_id} still {status} after {args.timeout:g} s", file=sys.stderr)
    elif code is not ExitCode.ok:
        extra = f": {reason}" if reason else ""
        print(f"gonio: scan {scan_id} {status}{extra}", file=sys.stderr)
    return code


def cmd_scan_submit(client: ServiceClient, args: argparse.Namespace) -> ExitCode:
    plan = load_plan(args.plan)
    scan = client.json("POST", f"{API}/scans", body=plan)
    scan_id = str(scan["id"])
    if args.json:
        print_json(scan)
    else:
        print(scan_id)
    sys.stdout.flush()
    return _wait_scan(client, scan_id, args) if args.wait else ExitCode.ok


def cmd_scan_wait(client: ServiceClient, args: argparse.Namespace) -> ExitCode:
    client.json("GET", _scan_path(args.id))  # 404 before any progress bar
    return _wait_scan(client, args.id, args)


def cmd_scan_preview(client: ServiceClient, args: argparse.Namespace) -> ExitCode:
    preview = client.json("POST", f"{API}/plans/preview", body=load_plan(args.plan))
    if args.json:
        print_json(preview)
        return ExitCode.ok
    estimated, naive = preview["estimated"]["total_s"], preview["naive"]["total_s"]
    print(f"points    {len(preview['points'])}")
    print(f"skipped   {len(preview['skipped'])}")
    for skipped in preview["skipped"]:
        print(f"  θi {skipped['theta_i']:g}° θr {skipped['theta_r']:g}° φ {skipped['phi']:g}° "
              f"λ {skipped['wavelength_nm']:g} nm: {skipped['reason']}")
    print(f"estimated {estimated:.1f} s "
          f"(naive order {naive:.1f} s, saving {naive - estimated:.1f} s)")
    return ExitCode.ok


def cmd_scan_list(client: ServiceClient, args: argparse.Namespace) -> ExitCode:
    params = {"status": args.status} if args.status else None
    scans = client.json("GET", f"{API}/scans", params=params)  # newest first
    if args.json:
        print_json(scans)
        return ExitCode.ok
    print(f"{'id':>6}  {'status':<11} {'points':>11}  {'plan':<18} {'sample':<16} created")
    for scan in scans:
        done, total = scan_progress(scan)
        sample = scan.get("sample") or {}
        material = sample.get("material") or sample.get("name") or ""
        print(f"{scan.get('id')!s:>6}  {scan.get('status', '?'):<11} "
              f"{f'{done}/{total}':>11}  {scan.get('preset') or 'grid':<18} {material:<16} "
              f"{str(scan.get('created_at', ''))[:19]}")
    return ExitCode.ok


def cmd_scan_status(client: ServiceClient, args: argparse.Namespace) -> ExitCode:
    scan = client.json("GET", _scan_path(args.id))
    print_json(scan)
    return ExitCode.ok


def _scan_action(action: str) -> Callable[[ServiceClient, argparse.Namespace], ExitCode]:
    def command(client: ServiceClient, args: argparse.Namespace) -> ExitCode:
        scan = client.json("POST", _scan_path(args.id, f"/{action}"))
        status = scan.get("status", "?") if isinstance(scan, dict) else "?"
        print(f"scan {args.id}: {status}", file=sys.stderr)
        if action == "resume" and getattr(args, "wait", False):
            return _wait_scan(client, args.id, args)
        return ExitCode.ok

    return command


def cmd_export(client: ServiceClient, args: argparse.Namespace) -> ExitCode:
    # The service's export routes write numbers losslessly (repr in CSV), unlike a re-encode.
    if args.frames and args.format != "nexus":
        raise ClientError(ExitCode.usage, "--frames needs --format nexus")
    if args.format == "nexus":
        if args.what not in (None, "scan"):
            raise ClientError(ExitCode.usage, "--format nexus is the whole scan in one file "
                              "(its Stokes table and captures included): drop --what")
        path = f"{API}/exports/scans/{args.scan}"
        params: dict[str, Any] | None = {"format": "nexus", "frames": args.frames}
    elif args.what == "scan":
        if args.format != "json":
            raise ClientError(ExitCode.usage, "--what scan is one JSON document (or one NeXus "
                              "file): use --format json or nexus")
        path, params = f"{API}/exports/scans/{args.scan}", None
    else:
        path = f"{API}/exports/scans/{args.scan}/{args.what or 'stokes'}"
        params = {"format": args.format}
    response = client.request("GET", path, params=params)
    if args.out is None:
        sys.stdout.buffer.write(response.content)
        sys.stdout.flush()
    else:
        args.out.write_bytes(response.content)
        print(f"wrote {args.out} ({len(response.content)} bytes)", file=sys.stderr)
        if args.format == "csv":
            _write_columns_sidecar(client, args)
    return ExitCode.ok


# The schema component that describes each exported table's columns (their units).
TABLE_SCHEMAS = {"stokes": "StokesRowOut", "captures": "CaptureOut"}


def _write_columns_sidecar(client: ServiceClient, args: argparse.Namespace) -> None:
    """`FILE.columns.json` beside a CSV file: each column's meaning and unit, as the service's
    own schema describes it (a CSV has no place for them; s0…s2 are not in watts)."""
    schema = client.json("GET", "/openapi.json")
    component = schema.get("components", {}).get("schemas", {}).get(
        TABLE_SCHEMAS[args.what or "stokes"])
    if not isinstance(component, dict):
        return
    header = args.out.read_text(encoding="utf-8").partition("\n")[0].strip().split(",")
    properties = component.get("properties", {})
    columns = {name: properties.get(name, {}).get("description", "") for name in header}
    sidecar = args.out.with_name(args.out.name + ".columns.json")
    sidecar.write_text(json.dumps({"table": args.what, "columns": columns}, indent=2,
                                  ensure_ascii=False) + "\n", encoding="utf-8")
    print(f"wrote {sidecar} (each column's meaning and unit)", file=sys.stderr)


def data_path(args: argparse.Namespace, tail: str) -> str:
    """The route of a scan's (the positional id) or a dataset's (``--dataset``) ``tail``."""
    if (args.scan is None) == (args.dataset is None):
        raise ClientError(ExitCode.usage, "give a scan id or --dataset ID (one of them)")
    if args.dataset is not None:
        return f"{API}/datasets/{args.dataset}{tail}"
    return _scan_path(args.scan, tail)


def wait_for_job(client: ServiceClient, job_id: str, args: argparse.Namespace, what: str
                 ) -> tuple[ExitCode, Mapping[str, Any]]:
    """Poll a job (`GET /inversions/{id}`, any kind) until it ends, with a progress bar."""
    print(f"{what} {job_id} queued", file=sys.stderr)
    return wait_until(
        lambda: client.json("GET", f"{API}/inversions/{job_id}"),
        JOB_ENDS,
        label=f"{what} {job_id}",
        progress=job_progress,
        detail=job_detail,
        poll=args.poll,
        timeout=args.timeout,
    )


def queue_job(client: ServiceClient, path: str, body: Mapping[str, Any],
              args: argparse.Namespace, what: str) -> tuple[ExitCode, Mapping[str, Any]] | None:
    """POST a job; without --wait print its id and return None, else wait for it to end."""
    job = client.json("POST", path, body=body)
    job_id = str(job["id"])
    if not args.wait:
        print(job_id)
        return None
    return wait_for_job(client, job_id, args, what)


def print_job(job: Mapping[str, Any], args: argparse.Namespace, verdict: str | None,
              render_table: Callable[[Mapping[str, Any]], str]) -> None:
    """A table for a person at a terminal; the whole JSON for a pipe, a file or --format
    json, with the verdict on stderr (stdout stays one JSON document)."""
    if wants_json(args):
        print_json(job)
        if verdict:
            print(verdict, file=sys.stderr)
    else:
        print(render_table(job))


def wants_json(args: argparse.Namespace) -> bool:
    """--format json, or no --format and stdout not a terminal (a pipe, a file)."""
    return bool(args.format == "json" or (args.format is None and not sys.stdout.isatty()))


def say_job_end(code: ExitCode, job: Mapping[str, Any], args: argparse.Namespace, what: str
                ) -> None:
    """On stderr: why a waited-for job did not succeed, or that the wait ran out."""
    job_id = job.get("id")
    if code is ExitCode.unsuccessful:
        print(f"gonio: {what} {job_id} {job.get('status')}: {job.get('error', '')}",
              file=sys.stderr)
    elif code is ExitCode.timed_out:
        print(f"gonio: {what} {job_id} not done after {args.timeout:g} s", file=sys.stderr)


def cmd_invert(client: ServiceClient, args: argparse.Namespace) -> ExitCode:
    # Imported here: pbrdf (the parameter names) costs a second, which other commands skip.
    from service.cli import inversion_report

    try:
        required = inversion_report.parse_required(args.require_determined)
    except ValueError as exc:
        raise ClientError(ExitCode.usage, str(exc)) from exc
    if required is not None and not args.wait:
        raise ClientError(ExitCode.usage, "--require-determined needs --wait")
    body: dict[str, Any] = load_plan(args.options) if args.options else {}
    if args.joint:
        body["mode"] = "joint"
    body.update(given(args, seed="seed", model="model", distribution="distribution"))
    queued = queue_job(client, data_path(args, "/inversions"), body, args, "inversion")
    if queued is None:
        return ExitCode.ok
    code, job = queued
    print_job(job, args, inversion_verdict(job), inversion_report.render_table)
    say_job_end(code, job, args, "inversion")
    if code is ExitCode.ok and required is not None:
        problems = inversion_report.not_determined(job, required)
        if problems:
            print(f"gonio: inversion {job.get('id')} done, but --require-determined failed: "
                  + "; ".join(problems), file=sys.stderr)
            return ExitCode.unsuccessful
    return code


# --- argument parsing ---------------------------------------------------------------------


def run(args: argparse.Namespace) -> int:
    try:
        url, api_key, http_timeout = resolve_connection(args)
    except EnvFileError as exc:
        print(f"gonio: {exc}", file=sys.stderr)
        return ExitCode.usage
    if not url.startswith(("http://", "https://")):
        print(f"gonio: --url must start with http:// or https://, got {url!r}",
              file=sys.stderr)
        return ExitCode.usage
    client = ServiceClient(url, api_key, timeout=http_timeout)
    try:
        return int(args.command_func(client, args))
    except ClientError as exc:
        print(f"gonio: {exc}", file=sys.stderr)
        return int(exc.code)
    except KeyboardInterrupt:
        print("\ngonio: interrupted; the service carries on", file=sys.stderr)
        return int(ExitCode.interrupted)
    finally:
        client.close()


def connection_parent() -> argparse.ArgumentParser:
    common = argparse.ArgumentParser(add_help=False)
    add_connection_options(common, global_level=False)
    return common


def wait_options() -> argparse.ArgumentParser:
    waiting = argparse.ArgumentParser(add_help=False)
    waiting.add_argument("--poll", type=positive_seconds, default=1.0, metavar="S",
                         help="seconds between status polls while waiting (default %(default)s)")
    waiting.add_argument("--timeout", type=positive_seconds, default=None, metavar="S",
                         help="with --wait: give up waiting after S seconds (exit 10)")
    return waiting


def register(sub: argparse._SubParsersAction) -> None:
    common, waiting = connection_parent(), wait_options()
    fmt = argparse.RawDescriptionHelpFormatter

    def leaf(parent: argparse._SubParsersAction, name: str, help_text: str,
             func: Callable[[ServiceClient, argparse.Namespace], ExitCode],
             *extra: argparse.ArgumentParser) -> argparse.ArgumentParser:
        p = parent.add_parser(name, help=help_text, description=help_text,
                              parents=[common, *extra], epilog=EXIT_CODES_HELP,
                              formatter_class=fmt)
        p.set_defaults(func=run, command_func=func)
        return p

    scan = sub.add_parser("scan", help="submit, list and control scans on a running service",
                          epilog=EXIT_CODES_HELP, formatter_class=fmt)
    scan_sub = scan.add_subparsers(dest="scan_command", required=True)

    p = leaf(scan_sub, "submit", "submit a plan (YAML body of POST /api/v1/scans); prints the id",
             cmd_scan_submit, waiting)
    p.add_argument("plan", help="plan file (YAML or JSON), or - for stdin")
    p.add_argument("--wait", action="store_true", help="wait until the scan ends, with progress")
    p.add_argument("--json", action="store_true", help="print the whole scan record, not the id")

    p = leaf(scan_sub, "preview", "check a plan and show its points, skipped ones and duration",
             cmd_scan_preview)
    p.add_argument("plan", help="plan file (YAML or JSON), or - for stdin")
    p.add_argument("--json", action="store_true", help="print the whole preview as JSON")

    p = leaf(scan_sub, "wait", "wait until a scan ends (exit code as for submit --wait)",
             cmd_scan_wait, waiting)
    p.add_argument("id")

    p = leaf(scan_sub, "list", "list scans", cmd_scan_list)
    p.add_argument("--status", help="only scans in this status (e.g. running)")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")

    p = leaf(scan_sub, "status", "print one scan's record as JSON", cmd_scan_status)
    p.add_argument("id")
    for action in ("pause", "resume", "abort"):
        p = leaf(scan_sub, action, f"{action} a scan", _scan_action(action),
                 *((waiting,) if action == "resume" else ()))
        p.add_argument("id")
        if action == "resume":
            p.add_argument("--wait", action="store_true", help="wait until the scan ends")

    p = leaf(sub, "export", "download a scan's Stokes points (or captures) as CSV or JSON, "
             "or the whole scan as one NeXus/HDF5 file", cmd_export)
    p.add_argument("scan", help="scan id")
    p.add_argument("--format", choices=("csv", "json", "nexus"), default="csv",
                   help="csv (default), json, or nexus: the whole scan as one .nxs file "
                   "(sample, instrument, Stokes table, captures, inversions)")
    p.add_argument("--what", choices=("stokes", "captures", "scan"), default=None,
                   help="stokes or captures table, or the whole scan as JSON "
                   "(default stokes)")
    p.add_argument("--frames", action="store_true",
                   help="with --format nexus: include the raw 16-bit frames (the scan must "
                   "have kept them: options.save_frames)")
    p.add_argument("--out", type=Path, default=None,
                   help="file to write (default stdout); a CSV file gets FILE.columns.json "
                   "beside it, each column's meaning and unit")

    p = leaf(sub, "invert", "start an inversion of a stored scan (or an imported dataset); "
             "prints the job id", cmd_invert, waiting)
    p.add_argument("scan", nargs="?", default=None, help="scan id")
    p.add_argument("--dataset", default=None, metavar="ID",
                   help="invert an imported dataset (gonio dataset import) instead of a scan")
    p.add_argument("--wait", action="store_true", help="wait for the result and print it")
    p.add_argument("--joint", action="store_true", help="fit DoLP and BRDF jointly")
    p.add_argument("--seed", type=int, default=None, help="GA seed, for a reproducible fit")
    p.add_argument("--model", default=None, metavar="NAME",
                   help="the pBRDF model fitted (paper, roughconductor, priest-meier, "
                   "pplastic; default paper); `gonio models` compares them")
    p.add_argument("--distribution", default=None, metavar="NAME",
                   help="the model's microfacet distribution (beckmann, ggx)")
    p.add_argument("--options", default=None,
                   help="YAML/JSON file with the request body (points, GA settings, ...)")
    p.add_argument("--format", choices=("table", "json"), default=None,
                   help="with --wait: the result as a table or the whole job as JSON "
                   "(default: a table on a terminal, JSON when piped or redirected)")
    p.add_argument("--require-determined", nargs="?", const="", default=None,
                   metavar="NAME,...",
                   help="with --wait: exit 6 when any parameter (or one of those named, "
                   "e.g. n,sigma) is undetermined by the data or at a bound (give the scan "
                   "id before it: a word after it is read as its names)")
