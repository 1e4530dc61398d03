"""The API's contract, fuzzed: schemathesis over the app's own OpenAPI schema.

Every operation of `/openapi.json` gets generated requests (fixed seed, a bounded number of
examples) sent to the ASGI app in-process (no network), with the admin key; every built-in
check runs on each response: no 5xx, only declared status codes and content types, bodies
that match the declared schema, schema-valid requests accepted, schema-invalid ones
rejected, auth enforced. A route that answers a status its schema does not declare, or
rejects a request its schema allows, fails here.

The app runs its whole lifespan (runner, jobs, schedules) on the in-test fake rig, so moves
and scans really run.
"""

from __future__ import annotations

import contextlib
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

import pytest
import requests
import schemathesis
from hypothesis import HealthCheck, seed, settings
from schemathesis.python import asgi

from service.app import create_app
from service.settings import Settings
from tests.service.rig_fakes import fake_rig

ADMIN_KEY = "contract-admin-key-0123456789"
MAX_EXAMPLES = 12
SEED = 20261215
REVOKE_PATH = "/api/v1/keys/{key_id}/revoke"
# One app serves every case and each case sees what the earlier ones left: on one xdist
# worker, in collection order, the run is the same on every machine (split across workers,
# which cases share an app would depend on timing).
pytestmark = pytest.mark.xdist_group("schema-contract")


# The app is built at import (a schema is needed to collect the tests) but starts nothing
# until the first request: schemathesis then runs its lifespan, stopped after the module.
DATA_DIR = Path(tempfile.mkdtemp(prefix="gonio-contract-"))
APP = create_app(
    Settings(data_dir=DATA_DIR, database_url=f"sqlite:///{DATA_DIR / 'gonio.sqlite3'}",
             admin_key=ADMIN_KEY,
             # schemathesis tries a wrong key on every operation and wants a 401 each time;
             # the limit of failed checks (a 429) is tested in test_auth_rate_limit.py.
             auth_failures=1_000_000),
    rig_factory=lambda _config: fake_rig()[0], idle_poll_s=0.05,
)
# Limits that live in the rig configuration (stage soft limits, the filter's range, the
# wheel's angles, the planner's geometry and separation rules) cannot be in a static schema:
# a schema-valid plan or move outside them is refused with a 422 naming the field, and that
# is the contract for these operations. Everywhere else a schema-valid request must pass.
RIG_LIMITED = "^/api/v1/(schedules|devices/.*)$"
# The same for the two plan operations, whose coverage phase is off: its cases are the schema's
# bounds, grids of up to 20,000 points, each planned (and for a scan stored and run) at seconds
# of CPU: over 5 of the file's 6 minutes. They get the examples and the fuzzed cases; the plan
# bounds are tested in test_bad_input.py and tests/service/plans/.
PLANNED = "^/api/v1/(scans|plans/preview)$"
# Rules across query parameters, which a schema cannot state: `frames=true` needs
# `format=nexus`; a pBSDF grid of at most 200,000 cells. A 422 names the parameter.
CROSS_PARAMETER = r"^/api/v1/(exports/scans/\{scan_id\}|inversions/\{job_id\}/pbsdf)$"
DOCUMENTS_PATH = "/api/v1/scans/{scan_id}/documents"
ACCEPTED = ["2xx", "401", "403", "404", "409"]
RIG_CHECKS = {"positive_data_acceptance": {"expected-statuses": [*ACCEPTED, "422"]}}
CONFIG = schemathesis.Config.from_dict({
    "seed": SEED,
    "operations": [{
        "include-path-regex": RIG_LIMITED,
        "include-method": "POST",
        "checks": RIG_CHECKS,
    }, {
        "include-path-regex": PLANNED,
        "include-method": "POST",
        "checks": RIG_CHECKS,
        "phases": {"coverage": {"enabled": False}},
    }, {
        "include-path-regex": CROSS_PARAMETER,
        "include-method": "GET",
        "checks": RIG_CHECKS,
    }, {
        # The event stream never ends by itself: schemathesis keeps what it sent before the
        # read deadline. Its first line comes at once, so a short deadline checks as much.
        "include-path": "/api/v1/events",
        "request-timeout": 0.5,
    }],
    "checks": {"positive_data_acceptance": {"expected-statuses": ACCEPTED}},
})
schema = schemathesis.openapi.from_dict(APP.openapi(), config=CONFIG)
schema.app = APP


@pytest.fixture(scope="module", autouse=True)
def _stop_app_after_module() -> Iterator[None]:
    yield
    asgi.shutdown_lifespans()
    shutil.rmtree(DATA_DIR, ignore_errors=True)


def pytest_generate_tests(metafunc: pytest.Metafunc) -> None:
    # The key the cases are sent with, as a parameter: it also makes each operation's test id
    # its own. Without a parameter, schemathesis 4.32 names every operation's item
    # `test_operation_keeps_its_contract` under pytest 9.2 (the id is built from the
    # `originalname` it passes), and pytest-xdist's loadgroup queue, keyed by id, kept one
    # operation of the 62: `make test` fuzzed only `GET /api/v1/model/dolp`.
    if "api_key" in metafunc.fixturenames:
        metafunc.parametrize("api_key", [ADMIN_KEY], ids=["admin"])


@schema.parametrize()
@seed(SEED)
# derandomize + no example database: the same cases on every run and every machine
@settings(max_examples=MAX_EXAMPLES, deadline=None, derandomize=True, database=None,
          suppress_health_check=list(HealthCheck))
def test_operation_keeps_its_contract(case: schemathesis.Case, api_key: str) -> None:
    # The bootstrap admin key (id 1) carries the whole run: revoking it would turn every
    # later case into a 401, so the fuzzer revokes some other id instead.
    if case.operation.path == REVOKE_PATH and case.path_parameters == {"key_id": 1}:
        case.path_parameters["key_id"] = 2
    headers = {"X-API-Key": api_key}
    follow = str((case.query or {}).get("follow")).lower() == "true"
    if case.operation.path == DOCUMENTS_PATH and follow:
        # Following a scan that has not ended keeps the body open by design (how a follower
        # ends is tested in test_documents.py): a read deadline there is no failure.
        with contextlib.suppress(requests.exceptions.ReadTimeout):
            case.call_and_validate(headers=headers, timeout=1.0)
        return
    case.call_and_validate(headers=headers)


def test_every_operation_is_a_test_of_its_own(request: pytest.FixtureRequest) -> None:
    # Every collected operation test has an id no other has (pytest-xdist runs by id).
    ids = [item.nodeid for item in request.session.items
           if getattr(item, "originalname", "").startswith("test_operation_keeps_its_contract")]
    assert ids and len(set(ids)) == len(ids)
    assert len(ids) <= len(list(schema.get_all_operations()))


def test_every_built_in_check_is_on() -> None:
    from schemathesis.checks import CHECKS, load_all_checks

    load_all_checks()
    names = CHECKS.get_all_names()
    assert "positive_data_acceptance" in names and "ignored_auth" in names
    off = [name for name in names if not schema.config.checks.get_by_name(name=name).enabled]
    assert off == []
