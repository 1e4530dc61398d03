"""The error answers every route may give, declared in its OpenAPI entry from what it uses.

A route's statuses follow from its dependencies and parameters, so they are derived here
once instead of being repeated on every decorator:

* it needs a key (`Viewer`, `Operator`, `Admin`, `Controller`): 401; a role above viewer: 403;
  429 after too many failed key checks from one address
* it needs the control lock (`Controller`): 409 when someone else holds it
* it reads the started services: 503 before the service has started
* it names a record in its path: 404
* it takes parameters or a body: 422, in FastAPI's validation shape; a body that is not
  JSON at all: 400; a body over the route's size limit: 413

and the statuses that come from what a route does (a scan's state, a device's failure) are
listed by route in `DOMAIN_STATUSES`. `tests/service/api/test_schema_contract.py` fuzzes
the app against the result, so a route answering anything undeclared fails the suite.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any, get_args

from fastapi import FastAPI
from fastapi.dependencies.models import Dependant
from fastapi.routing import APIRoute, iter_route_contexts
from pydantic import BaseModel, Field

from service.api.deps import Admin, Controller, Operator, Viewer, get_runtime, get_services


class ErrorOut(BaseModel):
    """The body of every error but a validation error: what went wrong, in words."""

    detail: str = Field(description="What went wrong, naming the thing or the state")


DESCRIPTIONS = {
    400: "The body could not be read as JSON (not UTF-8, or not a JSON document)",
    401: "No API key in `X-API-Key`, or an unknown or revoked one",
    403: "The key's role is too low for this",
    404: "No such record",
    409: "Conflicts with the present state (the control lock, a scan's status, a finished "
         "job, a taken name, the e-stop, an unreachable device)",
    413: "The request body is larger than this route takes (`GONIO_MAX_BODY_BYTES`; dataset "
         "uploads `GONIO_MAX_UPLOAD_BYTES`); the detail names the limit",
    422: "Input refused before anything happened; `loc` names the field, `msg` the range",
    429: "Too many failed API key checks from this address (`Retry-After` says when to try "
         "again), or too many event streams open",
    502: "A device failed to carry out the command (after its retries)",
    503: "The service is not started yet, or a part it needs is down",
}

# What a route does beyond its dependencies, by (method, path template).
DOMAIN_STATUSES: dict[tuple[str, str], tuple[int, ...]] = {
    ("POST", "/api/v1/keys"): (409,),
    ("POST", "/api/v1/scans"): (409,),  # a device of the rig is unreachable
    ("POST", "/api/v1/scans/{scan_id}/pause"): (409,),
    ("POST", "/api/v1/scans/{scan_id}/resume"): (409,),
    ("POST", "/api/v1/scans/{scan_id}/abort"): (409,),
    ("POST", "/api/v1/estop/release"): (409, 502),
    ("POST", "/api/v1/estop"): (502,),
    ("POST", "/api/v1/devices/{name}/move"): (409, 502),
    ("POST", "/api/v1/devices/{name}/home"): (409, 502),
    ("POST", "/api/v1/devices/{name}/reset-alarm"): (409, 502),
    ("POST", "/api/v1/devices/lctf/wavelength"): (409, 502),
    ("POST", "/api/v1/devices/analyzer/turn"): (409, 502),
    ("POST", "/api/v1/devices/measure"): (409, 502),
    ("POST", "/api/v1/inversions/{job_id}/cancel"): (409,),
    ("POST", "/api/v1/inversions/batch"): (404,),  # a scan its body names does not exist
    ("GET", "/api/v1/model/selection/{job_id}/dolp"): (409,),  # not done yet
    ("POST", "/api/v1/control/release"): (409,),
    ("POST", "/api/v1/datasets"): (413,),  # its body is read by the route, as a stream
    ("GET", "/api/v1/exports/scans/{scan_id}"): (409,),  # frames=true: none kept
    ("GET", "/api/v1/inversions/{job_id}/mitsuba"): (409,),  # not done, no Mitsuba model
    ("GET", "/api/v1/inversions/{job_id}/pbsdf"): (409,),  # not done
    ("GET", "/api/v1/sim/faults"): (409,),  # the rig is hardware
    ("PUT", "/api/v1/sim/faults"): (409,),
}


def _dependency(alias: Any) -> Callable[..., Any]:
    """The callable behind an `Annotated[..., Depends(f)]` alias of `service.api.deps`."""
    return get_args(alias)[1].dependency


KEYED = {_dependency(a) for a in (Viewer, Operator, Admin)}
ABOVE_VIEWER = {_dependency(a) for a in (Operator, Admin)}
LOCKED = {_dependency(Controller)}
STARTED = {get_services, get_runtime}


def _calls(dependant: Dependant) -> Iterator[Callable[..., Any]]:
    for sub in dependant.dependencies:
        if sub.call is not None:
            yield sub.call
        yield from _calls(sub)


def statuses_of(route: Any) -> set[int]:
    """The error statuses an API route (or its context in an included router) can answer."""
    calls = set(_calls(route.dependant))
    found: set[int] = set()
    if calls & (KEYED | LOCKED):
        found.update((401, 429))
    if calls & (ABOVE_VIEWER | LOCKED):
        found.add(403)
    if calls & LOCKED:
        found.add(409)
    if calls & STARTED:
        found.add(503)
    dependant = route.dependant
    if dependant.path_params:
        found.add(404)
    if dependant.body_params:
        found.update((400, 413))
    if dependant.path_params or dependant.query_params or dependant.body_params:
        found.add(422)
    for method in route.methods:
        found.update(DOMAIN_STATUSES.get((method, route.path_format), ()))
    return found


def _error_entry(status: int) -> dict[str, Any]:
    return {
        "description": DESCRIPTIONS[status],
        "content": {"application/json": {"schema": {"$ref": "#/components/schemas/ErrorOut"}}},
    }


def add_error_responses(app: FastAPI, schema: dict[str, Any]) -> dict[str, Any]:
    """`schema` (the app's OpenAPI document) with every route's error statuses declared;
    statuses a route declares itself, and FastAPI's own 422, are kept as they are."""
    for route in iter_route_contexts(app.routes):
        if not isinstance(route.original_route, APIRoute) or not route.include_in_schema:
            continue
        operations = schema["paths"].get(route.path_format, {})
        for method in route.methods:
            responses = operations.get(method.lower(), {}).setdefault("responses", {})
            for status in sorted(statuses_of(route)):
                if str(status) not in responses:
                    responses[str(status)] = (
                        _error_entry(status) if status != 422 else _validation_entry()
                    )
    components = schema.setdefault("components", {}).setdefault("schemas", {})
    components["ErrorOut"] = ErrorOut.model_json_schema()
    return schema


def _validation_entry() -> dict[str, Any]:
    return {
        "description": DESCRIPTIONS[422],
        "content": {"application/json": {
            "schema": {"$ref": "#/components/schemas/HTTPValidationError"}}},
    }


def declare_error_responses(app: FastAPI) -> None:
    """Make `app.openapi()` declare the error statuses (built once, like FastAPI's own)."""
    plain = app.openapi

    def openapi() -> dict[str, Any]:
        if app.openapi_schema is None:
            app.openapi_schema = add_error_responses(app, plain())
        return app.openapi_schema

    app.openapi = openapi  # type: ignore[method-assign]
