"""Datasets through the service, end to end: import → invert → export on the job queue, and
spectral jobs (several wavelengths, one job, `shared` parameters) for a dataset and a scan.

The data are the project's forward model with seeded noise (this is what another lab's
instrument would measure, in our angle convention); the criterion is the fit's own 95 %
intervals, as in the scan inversion tests.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

import pbrdf
from pbrdf.batch import Geometry
from tests.service.ops_app import run_scan, start_app, wait_job

TRUTH = pbrdf.MATERIALS["polypropylene"]
# Dispersion: n and k change across the band, the roughness does not.
SPECTRUM = {500.0: TRUTH.replace(n=1.52, k=0.75), 600.0: TRUTH,
            700.0: TRUTH.replace(n=1.44, k=0.66)}
QUICK = {"population_size": 16, "max_generations": 15, "patience": 4}


def _geometry(rng: np.random.Generator, count: int) -> tuple[np.ndarray, ...]:
    ti = rng.choice([30.0, 40.0, 50.0, 60.0], count)
    tr = rng.choice(np.arange(0.0, 61.0, 10.0), count)
    ph = rng.choice(np.arange(15.0, 346.0, 15.0), count)  # never φ = 0: no coincidence
    return ti, tr, ph


def _rows(params: pbrdf.Params, wavelength: float, rng: np.random.Generator, count: int,
          brdf: bool) -> list[dict[str, Any]]:
    ti, tr, ph = _geometry(rng, count)
    model = Geometry(ti, tr, ph).evaluate(params.to_array()[None, :])
    dolp = np.clip(model.dolp[0] + rng.normal(0.0, 0.003, count), 0.0, 1.0)
    f00 = model.f00[0] * (1.0 + rng.normal(0.0, 0.02, count))
    rows = []
    for i in range(count):
        row = {"theta_i": ti[i], "theta_r": tr[i], "phi": ph[i], "wavelength_nm": wavelength,
               "dolp": dolp[i], "dolp_sigma": 0.003}
        if brdf:
            row |= {"brdf": f00[i], "brdf_sigma": 0.02 * model.f00[0][i]}
        rows.append({k: float(v) for k, v in row.items()})
    return rows


def _csv(rows: list[dict[str, Any]]) -> str:
    header = list(rows[0])
    return "\n".join([",".join(header)] + [",".join(repr(r[h]) for h in header) for r in rows])


def test_import_invert_export_through_the_service(tmp_path: Path, database_url: str) -> None:
    rows = _rows(TRUTH, 633.0, np.random.default_rng(21), 150, brdf=True)
    with start_app(tmp_path, database_url) as client:
        r = client.post("/api/v1/datasets", params={"name": "another lab", "source": "synthetic"},
                        content=_csv(rows), headers={"Content-Type": "text/csv"})
        assert r.status_code == 201, r.text
        dataset_id = r.json()["id"]

        refused = client.post(f"/api/v1/datasets/{dataset_id}/inversions",
                              json={"shared": ["roughness"]})
        assert refused.status_code == 422 and "shared" in refused.text
        assert client.post("/api/v1/datasets/999/inversions", json={}).status_code == 404

        started = client.post(f"/api/v1/datasets/{dataset_id}/inversions",
                              json={"mode": "joint", "seed": 4, **QUICK})
        assert started.status_code == 202, started.text
        assert started.json()["dataset_id"] == dataset_id
        assert started.json()["scan_id"] is None
        job = wait_job(client, started.json()["id"])
        listed = client.get("/api/v1/inversions", params={"dataset_id": dataset_id}).json()
        exported = client.get(f"/api/v1/exports/inversions/{job['id']}").json()
        rows_back = client.get(f"/api/v1/exports/datasets/{dataset_id}/rows",
                               params={"format": "json"}).json()
    assert job["status"] == "done", job["error"]
    assert [j["id"] for j in listed] == [job["id"]]
    fit = job["result"]["inversion"]
    assert fit["joint"] is True and fit["weighted"] is True and fit["n_points"] == 150
    assert job["result"]["points"]["point_ids"] == list(range(150))  # row indices
    outside = {n: (v, fit["ci95"][n]) for n, v in TRUTH.as_dict().items()
               if not fit["ci95"][n][0] <= v <= fit["ci95"][n][1]}
    assert len(outside) <= 1, f"true values outside the 95 % intervals: {outside}"
    assert "by_wavelength" not in job["result"]  # one wavelength: the scan result's shape
    assert exported["dataset_id"] == dataset_id and exported["result"] == job["result"]
    assert [r["theta_r"] for r in rows_back] == [r["theta_r"] for r in rows]


def test_a_spectral_dataset_is_one_job_with_a_shared_sigma(
    tmp_path: Path, database_url: str
) -> None:
    rng = np.random.default_rng(8)
    rows = [row for w, p in SPECTRUM.items() for row in _rows(p, w, rng, 150, brdf=True)]
    with start_app(tmp_path, database_url) as client:
        dataset_id = client.post("/api/v1/datasets", json={"name": "spectrum", "rows": rows}
                                 ).json()["id"]
        # The joint fit's intervals are linearised only: another kind is refused, not ignored.
        for kind in ("profile", "bootstrap"):
            refused = client.post(f"/api/v1/datasets/{dataset_id}/inversions",
                                  json={"shared": ["sigma"], "intervals": kind, **QUICK})
            assert refused.status_code == 422 and "intervals" in refused.text, refused.text
        assert client.get("/api/v1/inversions").json() == []
        started = client.post(f"/api/v1/datasets/{dataset_id}/inversions",
                              json={"mode": "joint", "seed": 2, "shared": ["sigma"], **QUICK})
        assert started.status_code == 202, started.text
        job = wait_job(client, started.json()["id"])
        assert len(client.get("/api/v1/inversions").json()) == 1  # one job, three wavelengths
    assert job["status"] == "done", job["error"]
    result = job["result"]
    assert set(result["by_wavelength"]) == {"500", "600", "700"}
    assert "inversion" not in result
    spectral = result["spectral"]
    assert spectral["shared"] == ["sigma"]
    low, high = spectral["ci95"]["sigma"]
    assert low <= TRUTH.sigma <= high
    misses = 0
    for key, one in result["by_wavelength"].items():
        assert set(one) == {"inversion", "comparison", "points"}
        fit = one["inversion"]
        assert fit["params"]["sigma"] == spectral["shared_params"]["sigma"]
        assert fit["ci95"]["sigma"] == [low, high]
        assert one["points"]["count"] == 150 and one["comparison"]["references"]
        truth = SPECTRUM[float(key)]
        misses += sum(not fit["ci95"][n][0] <= getattr(truth, n) <= fit["ci95"][n][1]
                      for n in ("n", "k"))
    assert misses <= 1, result["by_wavelength"]  # 6 intervals at 95 %: ≤ 1 miss (P ≈ 0.97)
    assert result["points"]["count"] == 450


def test_a_scan_over_two_wavelengths_is_one_spectral_job(
    tmp_path: Path, database_url: str
) -> None:
    grid = {"grid": {"theta_i": [40, 50], "theta_r": {"start": 0, "stop": 60, "step": 20},
                     "phi": [150, 180], "wavelength_nm": [550, 650], "repeats": 1}}
    with start_app(tmp_path, database_url) as client:
        scan_id = run_scan(client, grid)
        one = client.post(f"/api/v1/scans/{scan_id}/inversions",
                          json={"wavelength_nm": 550, "compare": False, **QUICK})
        both = client.post(f"/api/v1/scans/{scan_id}/inversions",
                           json={"shared": ["sigma", "c"], "compare": False, **QUICK})
        assert one.status_code == 202 and both.status_code == 202, both.text
        single, spectral = wait_job(client, one.json()["id"]), wait_job(client, both.json()["id"])
    assert single["status"] == "done" and "inversion" in single["result"]
    assert spectral["status"] == "done", spectral["error"]
    by = spectral["result"]["by_wavelength"]
    assert set(by) == {"550", "650"}
    assert spectral["result"]["spectral"]["shared"] == ["sigma", "c"]
    assert by["550"]["inversion"]["params"]["c"] == by["650"]["inversion"]["params"]["c"]
    assert all(b["points"]["count"] == 16 and b["comparison"] is None for b in by.values())
